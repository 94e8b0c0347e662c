# expect: the top level must be a map
# at: 3:1
just some text
