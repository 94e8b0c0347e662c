# expect: 0.01 is shorter than the smallest step (time.adaptive.dt_min = 0.04)
# at: 10:20
# key: output.sample_interval
name: c
time:
  policy: adaptive
  adaptive:
    dt_min: 0.04
output:
  sample_interval: 0.01
