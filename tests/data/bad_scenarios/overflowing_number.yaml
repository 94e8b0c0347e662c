# expect: must be a finite number: 1e999 is outside the range of a double
# at: 6:16
# key: loading.sigma_n_mpa
name: x
loading:
  sigma_n_mpa: 1e999
