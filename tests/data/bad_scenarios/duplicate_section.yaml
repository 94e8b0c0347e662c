# expect: duplicate key 'time'
# at: 7:1
# key: time
name: x
time:
  dt: 0.1
time:
  duration: 10
