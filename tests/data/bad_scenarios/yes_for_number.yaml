# expect: expected a number, got 'yes'
# at: 6:14
# key: material.viscosity
name: x
material:
  viscosity: yes
