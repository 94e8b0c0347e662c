# expect: the scenario is empty (it holds only comments or blank lines)
# at: none

# nothing else here

