# expect: 'lsm\x1b[31m\x07' is not one of
# at: 6:11
# key: friction.method
name: c
friction:
  method: "lsm\e[31m\a"
