# expect: nesting is deeper than 32 levels
# at: 4:14
name: x
description: &loop [*loop]
