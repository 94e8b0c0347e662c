# The paper's gouge experiment (Place & Mora 1999, Figs. 13-14; docs/MODEL.md, E4): 128 x 128
# particles, two unbreakable elastic blocks with a gouge layer of grains between them. Grains
# of 3, 4, 7 and 10 particles, their numbers inversely proportional to their sizes, bonded
# strongly inside (r_break 1.5). Normal stress 150 MPa, plates dragged at +-0.00024 Vp,
# mu = 0.42 solved with the lsm method and an adaptive step (the predictive rule: the paper's
# Eqs. 98-100 without its redone steps, docs/VALIDATION.md section 7; rule: paper for the paper's).
# Between grains the paper says both "grains which are not bonded mutually" (set-up) and
# "r_break = 1.04 between grains" (Fig. 14). We take the first: bonded at 1.04 the layer is an
# intact solid that loads to mu_f ~ 16 over 19,000 time units before it first breaks
# (docs/VALIDATION.md), not the stick-slip of Fig. 14. The 1.04 reading is one option away:
#   --set material.r_break.between_grains=1.04 --set material.r_break.gouge_block=1.04
# The paper does not give the gouge thickness: 32 rows (a quarter of the height) here.
# Longer runs: --set time.duration=...; the heat-paradox sweep: scenarios/gouge_mu_sweep.yaml.
name: gouge
description: "Gouge, 128 x 128, grains 3-10, mu 0.42, r_break 1.5 in / 1.04 between, 150 MPa (Fig. 13)"
geometry:
  nx: 128
  block_rows: 48      # each elastic block, plate row included
  seed: 1             # the tiling's random stream derives from it
  gouge:
    rows: 32
    weights: {triangle: 0.3333333333333333, diamond: 0.25, hexagon: 0.14285714285714285,
              elongated_hexagon: 0.1}   # 1/size: the paper's distribution
material:
  mu: 0.42
  viscosity: 0.064
  r_break:
    block: unbreakable      # "the elastic region is unbreakable"
    grain: 1.5              # inside a grain
    between_grains: unbonded   # "grains which are not bonded mutually"
    gouge_block: unbonded      # nor to the blocks
loading:
  sigma_n_mpa: 150
  plate_speed_vp: 0.00024
friction:
  method: lsm
time:
  policy: adaptive
  dt: 0.2
  adaptive: {rule: predictive}
  duration: 20000     # ~6 minutes on one core
output:
  sample_interval: 10
  snapshot_interval: 2000
