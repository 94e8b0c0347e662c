# expect: '..' does not match the pattern
# at: 4:7
# key: name
name: ..
