# expect: must be > 0, got 0
# at: 8:36
# key: loading.schedule[1].sigma_n_mpa
name: x
loading:
  schedule:
    - {duration: 100}
    - {duration: 100, sigma_n_mpa: 0}
