# expect: must not be empty
# at: 4:7
# key: name
name: ""
