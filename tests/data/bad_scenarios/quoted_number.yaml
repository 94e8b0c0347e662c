# expect: expected a number, got the string "0.5" (write numbers without quotes)
# at: 6:7
# key: material.mu
name: x
material:
  mu: "0.5"
