# expect: YAML syntax error
# at: 7:5
name: x
material:
  mu: 0.5
  viscosity: [0.1, 0.2
time:
  dt: 0.1
