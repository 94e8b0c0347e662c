# expect: invalid UTF-8 (byte 0xe9)
# at: 4:17
name: x
description: café au lait
