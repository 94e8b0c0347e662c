# expect: 'runs/e1' does not match the pattern ^[A-Za-z0-9_-][A-Za-z0-9_.-]*$
# at: 4:7
# key: name
name: runs/e1
