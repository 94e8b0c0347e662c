# expect: needs more than 1e12 steps of time.dt = 1e-09
# at: 7:13
# key: time.duration
name: c
time:
  dt: 1.0e-9
  duration: 20000
