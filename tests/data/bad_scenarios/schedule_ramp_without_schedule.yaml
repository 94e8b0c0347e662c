# expect: needs a loading.schedule to ramp between
# at: 6:18
# key: loading.schedule_ramp
name: x
loading:
  schedule_ramp: 10
