# The heat-flow paradox (Place & Mora 1999, Fig. 15; docs/MODEL.md, E5): the gouge experiment of
# scenarios/gouge.yaml with the intrinsic friction from 0.1 to 3.2. The paper finds the heat
# generated up to ~10x below the theoretical mu N v (at mu 1.7) and about theory at 0.42.
#   lsm-runner scenarios/gouge_mu_sweep.yaml -j 2        # runs/gouge_mu_sweep/case_000 ...
#   /usr/bin/python3 analysis/gouge_validation.py --sweep runs/gouge_mu_sweep
name: gouge_mu_sweep
description: "Gouge, 128 x 128, 150 MPa: heat against theory for mu 0.1 ... 3.2 (Fig. 15)"
geometry:
  nx: 128
  block_rows: 48
  seed: 1
  gouge: {rows: 32}
material:
  viscosity: 0.064
  r_break: {block: unbreakable, grain: 1.5, between_grains: unbonded, gouge_block: unbonded}
loading: {sigma_n_mpa: 150, plate_speed_vp: 0.00024}
friction: {method: lsm}
time: {policy: adaptive, dt: 0.2, duration: 10000, adaptive: {rule: predictive}}  # as gouge.yaml
output: {sample_interval: 10}
sweep:
  mode: cartesian
  over:
    - key: material.mu
      values: [0.1, 0.2, 0.42, 0.8, 1.7, 3.2]
