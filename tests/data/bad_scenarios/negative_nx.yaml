# expect: must be >= 4, got -8
# at: 6:7
# key: geometry.nx
name: x
geometry:
  nx: -8
