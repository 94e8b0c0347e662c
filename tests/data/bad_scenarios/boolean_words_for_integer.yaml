# expect: expected an integer, got the boolean true
# at: 6:7
# key: geometry.nx
name: x
geometry:
  nx: true
