# expect: the string holds a byte that is not UTF-8
# at: 4:14
name: x
description: "a non-breaking\_space"
