# expect: must be > 1, got 0.5
# at: 6:20
# key: material.r_break.block
name: x
material:
  r_break: {block: 0.5}
