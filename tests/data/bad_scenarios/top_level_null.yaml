# expect: got an empty value (null)
# at: 4:1
---
~
