# expect: got a map
# at: 6:3
# key: material.mu
name: x
material:
  mu:
    value: 0.5
