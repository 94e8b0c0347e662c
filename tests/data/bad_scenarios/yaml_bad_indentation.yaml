# expect: YAML syntax error
# at: 6:3
name: x
material:
    mu: 0.5
  viscosity: 0.1
