# Slide-hold-slide (the laboratory healing protocol of Dieterich and Marone) on the paper's flat
# fault (Place & Mora 1999, Fig. 8; scenarios/flat_fault.yaml): steady sliding at 0.00024 Vp,
# then holds of 10, 100, 1000 and 10,000 time units with the plates still and the normal load held,
# each followed by sliding again (loading.schedule). The summary's loading.segments give the
# peak mu_f on reloading after each hold; docs/VALIDATION.md has the figures. Runs in a few
# minutes on one core.
name: slide_hold_slide
description: "Flat fault, 2 x (64 x 32), 300 MPa, mu 0.8: holds of 10, 100, 1000, 10000 time units"
geometry:
  nx: 64            # particles per row (periodic length 64 r0)
  block_rows: 32    # rows per block, plate row included
material:
  mu: 0.8           # intrinsic friction (Eq. 10)
  viscosity: 0.064  # artificial viscosity nu (Eq. 9)
  r_break:
    block: 1.1      # bonds break beyond 1.1 r0 (Eq. 2)
loading:
  sigma_n_mpa: 300          # normal stress on the plates, converted by Eq. 92
  rho_kg_m3: 3000
  vp_km_s: 5.196152422706632
  plate_speed_vp: 0.00024   # V = 0.00024 Vp, Vp = sqrt(9/8) in model units
  # Slide, then holds of 10, 100, 1000 and 10,000 time units (plates still, the load held), each
  # followed by a slide at V.
  schedule:
    - duration: 20000       # elastic loading and steady stick-slip at V
    - {duration: 10, plate_speed_vp: 0}
    - {duration: 6000, plate_speed_vp: 0.00024}
    - {duration: 100, plate_speed_vp: 0}
    - {duration: 6000, plate_speed_vp: 0.00024}
    - {duration: 1000, plate_speed_vp: 0}
    - {duration: 6000, plate_speed_vp: 0.00024}
    - {duration: 10000, plate_speed_vp: 0}
    - {duration: 6000, plate_speed_vp: 0.00024}
  normal_load_mode: independent   # Eq. 82
friction:
  method: lsm
time:
  policy: adaptive   # Eqs. 98-100; --set time.policy=fixed for a fixed step of time.dt
  dt: 0.2            # first step (adaptive) or the step (fixed)
  duration: 55110   # the schedule's end
  adaptive:
    dt0: 0.2
    dt_min: 0.04
    dt_max: 0.5
    K: 0.0005        # 2 V: at or below this |v|max the step is dt_max (stick phases)
    K_prime: 0.001   # 4 V: the step tends to dt0 K'/|v|max
    gamma1: 0.1
    gamma2: 0.9
output:
  sample_interval: 10
  snapshot_interval: 0
