# expect: unknown key 'mu' here; did you mean 'material.mu'?
# at: 5:1
# key: mu
name: x
mu: 0.5
