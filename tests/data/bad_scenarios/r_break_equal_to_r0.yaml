# expect: must be > 1, got 1.0 (a bond must survive its rest length r0 = 1); allowed: a number > 1 and <= 10, or "unbreakable"
# at: 7:12
# key: material.r_break.block
name: x
material:
  r_break:
    block: 1.0
