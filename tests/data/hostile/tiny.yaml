# The smallest valid scenario the hostile-use tests (tests/cli/test_hostile.py) start from.
name: v
geometry: {nx: 16, block_rows: 8}
time: {duration: 200}
checkpoint: {every_model_time: 100}
