# expect: must be > 0, got 0
# at: 6:7
# key: time.dt
name: x
time:
  dt: 0
