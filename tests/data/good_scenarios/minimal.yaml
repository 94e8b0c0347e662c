# The smallest valid scenario: everything else takes its schema default.
name: minimal
