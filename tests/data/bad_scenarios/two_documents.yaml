# expect: more than one YAML document
# at: 5:1
name: x
---
name: y
