# expect: must be > 0, got 0
# at: 6:16
# key: loading.sigma_n_mpa
name: x
loading:
  sigma_n_mpa: 0
