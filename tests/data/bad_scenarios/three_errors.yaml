# expect: unknown key 'mux'; did you mean 'mu'?
# at: 9:3
# key: material.mux
# Three errors, all reported at once: an unknown key, a value out of range (both found by the
# schema), and a step above the lattice vibration limit (found by the semantic checks).
name: three_errors
geometry: {nx: 16, block_rows: 8}
material:
  mux: 0.6
loading:
  sigma_n_mpa: -300
time:
  dt: 0.9
