# expect: expected a number > 0 and <= 1e+09, or "rigid", got a list
# at: 6:3
# key: loading.machine_stiffness_mpa_per_r0
name: x
loading:
  machine_stiffness_mpa_per_r0: [1000]
