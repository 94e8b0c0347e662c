# expect: expected a map, got a list
# at: 5:1
# key: geometry
name: x
geometry: [64, 32]
