# expect: must be a finite number, got .inf
# at: 6:13
# key: time.duration
name: x
time:
  duration: .inf
