# expect: missing required key 'name'
# at: 4:1
# key: name
geometry:
  nx: 8
