# expect: expected a map, got the number 0.8
# at: 5:11
# key: material
name: x
material: 0.8
