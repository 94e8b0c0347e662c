# expect: must be > 0, got 0
# at: 9:18
# key: loading.schedule[2].duration
name: x
loading:
  schedule:
    - {duration: 100, plate_speed_vp: 0.00024}
    - {duration: 100, plate_speed_vp: 0.0024}
    - {duration: 0, plate_speed_vp: 0.00024}
