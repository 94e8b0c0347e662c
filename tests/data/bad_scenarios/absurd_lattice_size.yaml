# expect: the lattice would have 8589934592 particles (nx 65536 x (2 x block_rows 65536 + gouge.rows 0)); the limit is 16777216
# at: 5:1
# key: geometry
name: x
geometry:
  nx: 65536
  block_rows: 65536
