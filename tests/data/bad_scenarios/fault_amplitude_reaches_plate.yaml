# expect: amplitude 30 reaches the plates: it must be < (block_rows - 2) * sqrt(3)/2 = 25.98076
# at: 5:31
# key: geometry.fault.amplitude
name: too_rough
geometry: {fault: {amplitude: 30}}
