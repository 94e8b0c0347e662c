# expect: unknown key 'geometri'; did you mean 'geometry'?
# at: 5:1
# key: geometri
name: x
geometri:
  nx: 8
