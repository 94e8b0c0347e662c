# expect: unbonded
# at: 7:12
# key: material.r_break.grain
name: unbonded_grain
material:
  r_break:
    grain: unbonded
