# expect: duplicate key 'mu' (first given at 6:3)
# at: 8:3
# key: material.mu
name: x
material:
  mu: 0.5
  viscosity: 0.1
  mu: 0.6
