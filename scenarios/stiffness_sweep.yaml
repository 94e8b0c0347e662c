# A compliant loading machine on the paper's flat fault (scenarios/flat_fault.yaml; docs/MODEL.md,
# "Machine stiffness"): the top plate driven through a spring of stiffness K from a load point
# moving at 0.00024 Vp, K from soft (100 MPa/r0, about a fifth of the two blocks' own shear
# stiffness, ~500 MPa/r0) to stiff (100,000 MPa/r0) and the rigid machine (the prescribed plate).
# The summary gives each case's events (count, slip, stress drop) and its machine section;
# docs/VALIDATION.md section 8 has the figures. 2 to 4 minutes with -j 1 (130 and 240 s
# measured on a shared machine):
#   lsm-runner scenarios/stiffness_sweep.yaml -j 1     # runs/stiffness_sweep/case_000 ... 006
#   /usr/bin/python3 analysis/stiffness_sweep.py runs/stiffness_sweep
name: stiffness_sweep
description: "Flat fault, 2 x (64 x 32), 300 MPa, mu 0.8: machine stiffness 100 MPa/r0 to rigid"
geometry: {nx: 64, block_rows: 32}
material: {mu: 0.8, viscosity: 0.064, r_break: {block: 1.1}}
loading: {sigma_n_mpa: 300, plate_speed_vp: 0.00024}
friction: {method: lsm}
# The softest spring needs ~18,000 t.u. to load the fault to its first slip (the stress rises
# at k_eff 2V); 40,000 leave it about ten cycles (one per r0 / (2V) = 1,964 t.u.).
time: {policy: adaptive, dt: 0.2, duration: 40000}
output: {sample_interval: 10, snapshot_interval: 0}
sweep:
  mode: cartesian
  over:
    - key: loading.machine_stiffness_mpa_per_r0
      values: [100, 300, 1000, 3000, 10000, 100000, rigid]
