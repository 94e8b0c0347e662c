# expect: integers must be written in decimal, got 0x40
# at: 6:7
# key: geometry.nx
name: x
geometry:
  nx: 0x40
