# lsm's flat-fault benchmark in ESyS-Particle 2.3, timed by bench/compare_peers.py.
#
#   mpirun -np $((W + 1)) esysparticle flat_fault.py        (one master + W workers)
#
# Settings come from the environment: PEER_WORKERS (W, default 1), PEER_STEPS (default
# 20000), PEER_DT (default 0.1), PEER_PERIODIC (default 1 when W >= 2, else 0: ESyS makes a
# boundary circular only when the domain is split in that direction, so with one worker x
# stays open and the seam bonds are left out).
#
# The closest ESyS model of the lsm set-up: particles of radius 1/2 and mass 1 on a triangular
# lattice, linear bonds (k = 1) inside each block that break beyond 1.1 r0, frictional contacts
# (repulsion k = 1, shear spring k_s = 1 capped at mu = 0.8) between unbonded touching
# particles, viscosity -nu m v. ESyS has no rigid plate rows: the outer rows are tied by one
# spring each to a wall, and a Python hook run before every step moves the walls by -/+ V dt
# and servo-loads them with the plates' normal force.
import math
import os
import sys
import time

from esys.lsm import (LsmMpi, NRotSphere, NRotBondPrms, NRotFrictionPrms,
                      NRotBondedWallPrms, LinDampingPrms, Runnable)
from esys.lsm.util import Vec3, BoundingBox
from esys.lsm.geometry import TaggedIdConnection

workers = int(os.environ.get("PEER_WORKERS", "1"))
steps = int(os.environ.get("PEER_STEPS", "20000"))
dt = float(os.environ.get("PEER_DT", "0.1"))
periodic = int(os.environ.get("PEER_PERIODIC", "1" if workers >= 2 else "0"))

NX, ROWS_PER_BLOCK = 64, 32
ROWS = 2 * ROWS_PER_BLOCK
RADIUS = 0.5
ROW_GAP = math.sqrt(3.0) / 2.0
SPEED = 0.0002546                 # V = 0.00024 Vp
LOAD = 0.00481 * NX               # total normal force on one plate row (300 MPa, Eq. 92)
NU, MU = 0.064, 0.8
INNER, LOW_ROW, HIGH_ROW = 1, 2, 3

sim = LsmMpi(numWorkerProcesses=workers, mpiDimList=[workers, 1, 1])
# cells wider than a diameter plus the Verlet skin; a circular x needs a whole number of them
sim.initNeighbourSearch(particleType="NRotSphere", gridSpacing=2.0, verletDist=0.2)
sim.setTimeStepSize(dt)
sim.force2dComputations(True)
top = RADIUS + (ROWS - 1) * ROW_GAP
sim.setSpatialDomain(bBox=BoundingBox(Vec3(0.0, -2.0, 0.0), Vec3(float(NX), top + RADIUS + 2.0, 0.0)),
                     circDimList=[bool(periodic), False, False])


def index(col, row):
    return row * NX + col


particles = []
for row in range(ROWS):
    for col in range(NX):
        sphere = NRotSphere(id=index(col, row), radius=RADIUS, mass=1.0,
                            posn=Vec3(0.25 + col + 0.5 * (row % 2), RADIUS + row * ROW_GAP, 0.0))
        sphere.setTag(LOW_ROW if row == 0 else HIGH_ROW if row == ROWS - 1 else INNER)
        particles.append(sphere)
sim.createParticles(particles)     # in one call: one call per particle costs a barrier each

# lattice neighbours listed explicitly (ESyS's neighbour finder ignores the circular x);
# none across the fault between row ROWS_PER_BLOCK - 1 and row ROWS_PER_BLOCK
bonds = []
for row in range(ROWS):
    for col in range(NX):
        ends = []
        if col + 1 < NX or periodic:
            ends.append(((col + 1) % NX, row))
        if row + 1 < ROWS and row + 1 != ROWS_PER_BLOCK:
            for c in ((col - 1, col) if row % 2 == 0 else (col, col + 1)):
                if periodic or 0 <= c < NX:
                    ends.append((c % NX, row + 1))
        bonds.extend(TaggedIdConnection(index(col, row), index(c, r), 1) for c, r in ends)
sim.createConnections(bonds)

sim.createWall(name="low_wall", posn=Vec3(0.0, 0.0, 0.0), normal=Vec3(0.0, 1.0, 0.0))
sim.createWall(name="high_wall", posn=Vec3(0.0, top + RADIUS, 0.0), normal=Vec3(0.0, -1.0, 0.0))
sim.createInteractionGroup(NRotBondPrms(name="bonds", normalK=1.0, breakDistance=0.1, tag=1,
                                        scaling=False))
sim.createInteractionGroup(NRotFrictionPrms(name="contacts", normalK=1.0, dynamicMu=MU,
                                            shearK=1.0, scaling=False))
sim.createExclusion(interactionName1="bonds", interactionName2="contacts")
sim.createInteractionGroup(NRotBondedWallPrms(name="low_tie", wallName="low_wall", normalK=1.0,
                                              particleTag=LOW_ROW))
sim.createInteractionGroup(NRotBondedWallPrms(name="high_tie", wallName="high_wall", normalK=1.0,
                                              particleTag=HIGH_ROW))
sim.createInteractionGroup(LinDampingPrms(name="viscosity", viscosity=NU, maxIterations=100))
sim.setNumTimeSteps(steps)


class Plates(Runnable):
    def __init__(self, s):
        Runnable.__init__(self)
        self.s = s
        self.shift = SPEED * dt

    def run(self):
        self.s.applyForceToWall("high_tie", Vec3(0.0, -LOAD, 0.0))
        self.s.applyForceToWall("low_tie", Vec3(0.0, LOAD, 0.0))
        self.s.moveWallBy("high_wall", Vec3(self.shift, 0.0, 0.0))
        self.s.moveWallBy("low_wall", Vec3(-self.shift, 0.0, 0.0))


plates = Plates(sim)               # ESyS keeps no reference of its own
sim.addPreTimeStepRunnable(plates)

n = sim.getNumParticles()
start = time.time()
sim.run()
loop = time.time() - start
print("RESULT particles=%d steps=%d workers=%d periodic=%d loop_seconds=%.4f"
      % (n, steps, workers, periodic, loop))
sys.stdout.flush()
