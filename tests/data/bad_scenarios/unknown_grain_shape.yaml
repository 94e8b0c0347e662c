# expect: pentagon
# at: 6:21
# key: geometry.gouge.weights.pentagon
name: pentagon
geometry:
  gouge: {weights: {pentagon: 1}}
