# Swept strings are values, not YAML: "a: b" is not a map, "'quoted'" keeps its quotes.
name: strings
geometry: {nx: 16, block_rows: 8}
time: {duration: 100}
checkpoint: {every_model_time: 100}
sweep:
  over:
    - key: description
      values: ["a: b", "'quoted'"]
