# expect: dt_min 0.3 exceeds dt_max 0.2
# at: 10:13
# key: time.adaptive.dt_min
name: dt_bounds
time:
  policy: adaptive
  adaptive:
    dt0: 0.2
    dt_max: 0.2
    dt_min: 0.3
