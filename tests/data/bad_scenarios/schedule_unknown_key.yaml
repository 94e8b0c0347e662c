# expect: did you mean 'plate_speed_vp'?
# at: 8:7
# key: loading.schedule[0].plate_sped_vp
name: x
loading:
  schedule:
    - duration: 100
      plate_sped_vp: 0.001
