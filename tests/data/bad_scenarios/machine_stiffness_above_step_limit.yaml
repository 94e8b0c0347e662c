# expect: makes the top plate vibrate too fast for the largest step 0.1: velocity Verlet needs a step below 2/sqrt(6 + K)
# at: 6:33
# key: loading.machine_stiffness_mpa_per_r0
name: x
loading:
  machine_stiffness_mpa_per_r0: 1.0e+8
time:
  dt: 0.1
