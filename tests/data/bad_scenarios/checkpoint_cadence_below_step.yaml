# expect: 1e-300 is shorter than the smallest step (time.dt = 0.1)
# at: 6:21
# key: checkpoint.every_model_time
name: c
checkpoint:
  every_model_time: 1e-300
