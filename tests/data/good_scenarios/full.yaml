# Every field set, each to a value other than its default (tests/unit/test_scenario.cpp checks
# them one by one).
name: full-E1.variant_2
description: every field set to a non-default value
geometry:
  nx: 128
  block_rows: 16
material:
  mu: 0.42
  viscosity: 0.01
  r_break:
    block: 1.5
loading:
  sigma_n_mpa: 150
  rho_kg_m3: 2700
  vp_km_s: 6.0
  plate_speed_vp: 0.001
  normal_load_mode: symmetric
friction:
  method: lsm
time:
  policy: fixed
  dt: 0.05
  duration: 500
output:
  sample_interval: 2.5
