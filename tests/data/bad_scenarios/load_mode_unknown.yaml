# expect: 'symetric' is not one of: independent, symmetric; did you mean 'symmetric'?
# at: 6:21
# key: loading.normal_load_mode
name: x
loading:
  normal_load_mode: symetric
