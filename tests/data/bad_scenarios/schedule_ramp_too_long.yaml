# expect: not longer than loading.schedule_ramp = 50
# at: 9:18
# key: loading.schedule[1].duration
name: x
loading:
  schedule_ramp: 50
  schedule:
    - {duration: 100, plate_speed_vp: 0.00024}
    - {duration: 50, plate_speed_vp: 0.0024}
