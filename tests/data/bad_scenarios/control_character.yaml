# expect: control character 0x07 is not allowed
# at: 4:18
name: x
description: bell
