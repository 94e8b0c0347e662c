# expect: must be an integer (digits only), got 1e3
# at: 6:15
# key: geometry.block_rows
name: x
geometry:
  block_rows: 1e3
