# expect: must be at most 64 characters long, got 65
# at: 4:7
# key: name
name: aaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaa
