# expect: 'breakable' is not one of: unbreakable; did you mean 'unbreakable'?
# at: 7:12
# key: material.r_break.block
name: x
material:
  r_break:
    block: breakable
