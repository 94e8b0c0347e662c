# expect: must be >= 0
# at: 8:24
# key: geometry.gouge.weights.hexagon
name: negative_weight
geometry:
  gouge:
    rows: 8
    weights: {hexagon: -1}
