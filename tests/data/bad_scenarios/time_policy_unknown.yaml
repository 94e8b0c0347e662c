# expect: 'variable' is not one of: fixed, adaptive
# at: 5:16
# key: time.policy
name: x
time: {policy: variable}
