# expect: must be > 0
# at: 7:25
# key: geometry.fault.correlation_length
name: zero_correlation
geometry:
  fault:
    correlation_length: 0
