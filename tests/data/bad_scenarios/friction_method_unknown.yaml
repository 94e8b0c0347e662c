# expect: 'coulomb' is not one of: none, iterative, cundall, lsm
# at: 6:11
# key: friction.method
name: x
friction:
  method: coulomb
