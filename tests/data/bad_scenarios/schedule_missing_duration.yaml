# expect: missing required key 'duration'
# at: 8:7
# key: loading.schedule[1].duration
name: x
loading:
  schedule:
    - duration: 100
    - plate_speed_vp: 0
