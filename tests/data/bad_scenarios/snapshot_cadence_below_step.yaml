# expect: 1e-300 is shorter than the smallest step (time.dt = 0.1)
# at: 6:22
# key: output.snapshot_interval
name: c
output:
  snapshot_interval: 1.0e-300
