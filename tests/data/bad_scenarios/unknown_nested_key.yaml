# expect: unknown key 'viscosty'; did you mean 'viscosity'?
# at: 7:3
# key: material.viscosty
name: x
material:
  mu: 0.5
  viscosty: 0.1
