# expect: must be >= 0, got -0.001
# at: 6:19
# key: loading.plate_speed_vp
name: x
loading:
  plate_speed_vp: -0.001
