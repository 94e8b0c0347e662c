# expect: unexpected ',' outside any [ ] or { }
# at: 3:32
{name: x, time: {duration: 10}},
