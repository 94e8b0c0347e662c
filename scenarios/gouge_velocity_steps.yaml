# A velocity-step test (the laboratory protocol of Dieterich and Ruina) on the paper's gouge
# (Place & Mora 1999, Figs. 13-14; scenarios/gouge.yaml, E4): the plates' speed steps from
# 0.00024 Vp up tenfold and back, each change ramped over 100 time units (loading.schedule).
# The layer's mu_f is periodic at both speeds, a pair of slow slips per 2 r0 of relative plate
# travel (3,928 time units at 0.00024 Vp, 393 at 0.0024 Vp; docs/VALIDATION.md sections 5
# and 8), so its steady state is that limit cycle: each segment is long enough for one cycle of transient and
# two whole cycles after it at the slow speed (seven at the fast one), over which
# analysis/rate_state.py --cycle 2 averages mu_f. docs/VALIDATION.md section 8 has the figures.
# About 4 minutes of CPU on one core:
#   lsm-runner scenarios/gouge_velocity_steps.yaml      # runs/gouge_velocity_steps
#   /usr/bin/python3 analysis/rate_state.py runs/gouge_velocity_steps --cycle 2
name: gouge_velocity_steps
description: "Gouge, 128 x 128, grains 3-10, mu 0.42, 150 MPa: V/Vp 0.00024 -> 0.0024 -> 0.00024"
geometry:
  nx: 128
  block_rows: 48      # each elastic block, plate row included
  seed: 1
  gouge:
    rows: 32
    weights: {triangle: 0.3333333333333333, diamond: 0.25, hexagon: 0.14285714285714285,
              elongated_hexagon: 0.1}   # 1/size: the paper's distribution
material:
  mu: 0.42
  viscosity: 0.064
  r_break:
    block: unbreakable
    grain: 1.5
    between_grains: unbonded
    gouge_block: unbonded
loading:
  sigma_n_mpa: 150
  plate_speed_vp: 0.00024
  # 14,000 at V: loading from rest (the first slip) and two whole cycles; 3,200 at 10 V: one
  # cycle of transient and seven whole; 12,000 back at V: one cycle and two whole.
  schedule:
    - duration: 14000
    - duration: 3200
      plate_speed_vp: 0.0024
    - duration: 12000
      plate_speed_vp: 0.00024
  schedule_ramp: 100
friction:
  method: lsm
time:
  policy: adaptive
  dt: 0.2
  adaptive: {rule: predictive}
  duration: 29200     # the schedule's end
output:
  sample_interval: 10
  snapshot_interval: 0
