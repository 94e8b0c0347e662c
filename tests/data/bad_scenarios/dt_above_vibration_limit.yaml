# expect: must be < 0.816496580927726, got 0.82 (2/sqrt(6) is the lattice vibration limit)
# at: 6:7
# key: time.dt
name: x
time:
  dt: 0.82
