# expect: invalid UTF-8 (byte 0xff)
# at: 4:1
name: x
ÿşı€binary‰PNG

