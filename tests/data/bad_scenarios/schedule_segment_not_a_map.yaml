# expect: expected a map, got the number 100
# at: 7:7
# key: loading.schedule[0]
name: x
loading:
  schedule:
    - 100
