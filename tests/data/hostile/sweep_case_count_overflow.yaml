# 5 axes of 8192 values: 8192^5 = 2^65 cases, which overflowed a 64-bit count to 0 (the sweep
# ran once, unswept, exit 0). Must be refused: more than 100000 cases.
name: overflow
geometry: {nx: 16, block_rows: 8}
time: {duration: 200}
sweep:
  mode: cartesian
  over:
    - key: material.mu
      range: {from: 0.0001, to: 0.0002, count: 8192}
    - key: material.viscosity
      range: {from: 0.0001, to: 0.0002, count: 8192}
    - key: loading.sigma_n_mpa
      range: {from: 0.0001, to: 0.0002, count: 8192}
    - key: loading.plate_speed_vp
      range: {from: 0.0001, to: 0.0002, count: 8192}
    - key: friction.cundall.ks
      range: {from: 0.0001, to: 0.0002, count: 8192}
