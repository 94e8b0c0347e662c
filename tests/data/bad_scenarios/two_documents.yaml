# expect: more than one YAML document
# at: 4:1
name: x
---
name: y
