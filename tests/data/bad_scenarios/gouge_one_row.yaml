# expect: a gouge layer needs at least 2 rows (the smallest grain, a triangle, spans two), got 1
# at: 6:17
# key: geometry.gouge.rows
name: thin_gouge
geometry:
  gouge: {rows: 1}
