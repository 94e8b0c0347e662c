# expect: must be > 0, got -100
# at: 6:33
# key: loading.machine_stiffness_mpa_per_r0
name: x
loading:
  machine_stiffness_mpa_per_r0: -100
