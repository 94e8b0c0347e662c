# expect: tab character used for indentation
# at: 5:1
name: x
geometry:
	nx: 8
