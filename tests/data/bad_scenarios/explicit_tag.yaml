# expect: explicit YAML tags such as '!!float' are not supported
# at: 6:7
# key: material.mu
name: x
material:
  mu: !!float 0.5
