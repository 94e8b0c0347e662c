# expect: expected a number, got 'high'
# at: 6:7
# key: material.mu
name: x
material:
  mu: high
