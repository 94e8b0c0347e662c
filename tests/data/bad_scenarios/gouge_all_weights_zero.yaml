# expect: every grain weight is 0: no grain shape could be drawn
# at: 8:5
# key: geometry.gouge.weights
name: no_shapes
geometry:
  gouge:
    rows: 8
    weights: {triangle: 0, diamond: 0, hexagon: 0, elongated_hexagon: 0}
