# expect: keys must be plain names, got a list
# at: 4:1
name: x
[a, b]: 1
