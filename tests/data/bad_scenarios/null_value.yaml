# expect: got an empty value (null)
# at: 6:3
# key: time.dt
name: x
time:
  dt:
  duration: 10
