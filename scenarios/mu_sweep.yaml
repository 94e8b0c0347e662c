# The paper's E2 (Fig. 11) as a sweep: the flat fault at 300 MPa with mu from 0.1 to 0.9.
#   lsm-runner scenarios/mu_sweep.yaml -j 2          # runs/mu_sweep/case_000 ... case_008
#   /usr/bin/python3 analysis/sweep_plots.py runs/mu_sweep
#   lsm-runner scenarios/mu_sweep.yaml --emit-slurm mu_sweep.sh   # the same on a cluster
name: mu_sweep
description: "Flat fault, 2 x (64 x 32), 300 MPa: mu_f and mu_h against mu (Fig. 11)"
geometry: {nx: 64, block_rows: 32}
material: {viscosity: 0.064, r_break: {block: 1.1}}
loading: {sigma_n_mpa: 300, plate_speed_vp: 0.00024}
friction: {method: lsm}
time: {policy: adaptive, dt: 0.2, duration: 20000, adaptive: {rule: predictive}}  # as flat_fault.yaml
output: {sample_interval: 10}
sweep:
  mode: cartesian
  over:
    - key: material.mu
      range: {from: 0.1, to: 0.9, count: 9}
