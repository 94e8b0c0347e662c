# expect: known keys here: mu, r_break, viscosity
# at: 5:12
# key: material.colour
name: x
material: {colour: red}
