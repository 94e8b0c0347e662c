# expect: must be a finite number, got -.inf
# at: 6:20
# key: output.sample_interval
name: x
output:
  sample_interval: -.inf
