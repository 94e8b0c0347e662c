# expect: unexpected ',' outside any [ ] or { }
# at: 3:1
, name: x
