# The paper's free-particle gouge (Place & Mora 1999, Fig. 16; docs/MODEL.md, E6): 128 x 128
# particles with r_break 1.05 everywhere, so that the rough fault grinds the blocks down to single
# particles (irrotational units that can only slip), mu = 0.85. The paper does not give the
# roughness or the load: a seeded profile of peak 3 r0 and correlation length 8 r0, and the
# gouge experiment's 150 MPa.
name: free_particle_gouge
description: "Free-particle gouge, 128 x 128, r_break 1.05 everywhere, mu 0.85, rough fault (Fig. 16)"
geometry:
  nx: 128
  block_rows: 64
  seed: 1
  fault:
    amplitude: 3.0           # r0, peak height of the profile
    correlation_length: 8.0  # r0
material:
  mu: 0.85
  viscosity: 0.064
  r_break:
    block: 1.05
loading:
  sigma_n_mpa: 150
  plate_speed_vp: 0.00024
friction:
  method: lsm
time:
  policy: adaptive
  dt: 0.2
  duration: 20000
output:
  sample_interval: 10
  snapshot_interval: 2000
