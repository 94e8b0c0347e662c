# expect: the top level must be a map of keys such as 'name: ...', got a list
# at: 3:1
- name: x
- geometry: {nx: 8}
