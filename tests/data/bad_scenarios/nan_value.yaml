# expect: must be a finite number, got .nan
# at: 6:7
# key: material.mu
name: x
material:
  mu: .nan
