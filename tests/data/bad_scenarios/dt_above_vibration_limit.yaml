# expect: must be < 2/sqrt(6) = 0.8165 (the lattice vibration limit: velocity Verlet is unstable above it), got 0.82
# at: 6:7
# key: time.dt
name: x
time:
  dt: 0.82
