# expect: must be >= -0.5, got -0.6
# at: 9:23
# key: loading.schedule[1].plate_speed_vp
name: x
loading:
  schedule:
    - duration: 100
    - duration: 100
      plate_speed_vp: -0.6
