# The paper's flat-fault experiment (Place & Mora 1999, Figs. 8-10; docs/MODEL.md, E1): two elastic
# blocks of 64 x 32 particles, flat fault (a row boundary), periodic along x, rigid plates
# pressed with 300 MPa and dragged at +-0.00024 Vp, intrinsic friction mu = 0.8 solved with
# the paper's lsm method, with an adaptive time step (Eqs. 98-100, the predictive rule: see
# time.adaptive below). The default duration runs in
# about a minute on one core and covers the elastic loading and about 50 stick-slip cycles
# (one per ~2000 time units).
# Longer runs: --set time.duration=250000 (the paper's run length).
name: flat_fault
description: "Flat fault, 2 x (64 x 32), 300 MPa, mu 0.8, nu 0.064, r_break 1.1 (Fig. 8)"
geometry:
  nx: 64            # particles per row (periodic length 64 r0)
  block_rows: 32    # rows per block, plate row included
material:
  mu: 0.8           # intrinsic friction (Eq. 10)
  viscosity: 0.064  # artificial viscosity nu (Eq. 9)
  r_break:
    block: 1.1      # bonds break beyond 1.1 r0 (Eq. 2)
loading:
  sigma_n_mpa: 300          # normal stress on the plates, converted by Eq. 92
  rho_kg_m3: 3000
  vp_km_s: 5.196152422706632
  plate_speed_vp: 0.00024   # V = 0.00024 Vp, Vp = sqrt(9/8) in model units
  normal_load_mode: independent   # Eq. 82
friction:
  method: lsm
time:
  policy: adaptive   # Eqs. 98-100; --set time.policy=fixed for a fixed step of time.dt
  dt: 0.2            # first step (adaptive) or the step (fixed)
  duration: 100000
  adaptive:
    dt0: 0.2
    dt_min: 0.04
    dt_max: 0.5
    K: 0.0005        # 2 V: at or below this |v|max the step is dt_max (stick phases)
    K_prime: 0.001   # 4 V: the step tends to dt0 K'/|v|max
    gamma1: 0.1
    gamma2: 0.9
    # Eqs. 98-100 with the step predicted from the trend of |v|max instead of halved and redone
    # (docs/MODEL.md, "Adaptive time step"): the paper's energy error at ~35 % less CPU, the
    # same events (docs/VALIDATION.md section 7). The paper's own rule: rule: paper.
    rule: predictive
output:
  sample_interval: 10
  snapshot_interval: 2000   # ParaView: open snapshots.xdmf
