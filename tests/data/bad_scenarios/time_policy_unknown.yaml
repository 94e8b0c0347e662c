# expect: 'adaptive' is not one of: fixed
# at: 5:16
# key: time.policy
name: x
time: {policy: adaptive}
