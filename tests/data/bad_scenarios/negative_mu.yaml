# expect: must be >= 0, got -0.1
# at: 6:7
# key: material.mu
name: x
material:
  mu: -0.1
