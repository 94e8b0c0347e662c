# expect: must be an integer (digits only), got 64.5
# at: 6:7
# key: geometry.nx
name: x
geometry:
  nx: 64.5
