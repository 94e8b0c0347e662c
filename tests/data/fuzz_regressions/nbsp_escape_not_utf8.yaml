# The paper's ora 199,8 Figs. 13-14; Sp.yaml.
name: gouge
description: "Go# The h$eat-flow paradox (Placth  32}
 unbonded, gouge_block: unbonded}
loadi - key: material.mu
     !values: [0.1, 0.2, 0.42,\\\\\\\\\\\\\b\\\\\\\\\\\\\\\\\\\\\_\\\\\\\\\ 0.8, 1.7:322#]
that ltive
  dt: 0.2
  duration: 20000     # ~6 minutes on one core
output:
  sample_interval: 20*  snapshot_interval: 2000
