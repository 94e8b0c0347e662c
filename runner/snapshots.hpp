// Particle snapshots for ParaView: one HDF5 file per snapshot and the XDMF index of them all,
// both driven by one table of the datasets a snapshot holds.
#pragma once

#include <string>
#include <vector>

#include "lsm/model.hpp"
#include "lsm/state.hpp"
#include "lsm/workspace.hpp"

namespace lsm::io {

// Per particle: its grain's cumulative rotation (rad) and angular velocity (rad per time unit),
// NaN outside grains of two particles or more (GrainBodies::particle_fields); empty: all NaN.
struct SnapshotGrains {
    std::vector<double> rotation, omega;
};

// Writes the snapshot of `state` to `path` atomically (positions and velocities as x, y = z, 0
// triples; speed, radius, friction heat, particle kind, broken bonds, region, grain, grain
// rotation and grain angular velocity per particle; the bonds as line cells; the touching
// unbonded pairs `contacts` of the last force pass, i.e. at the state's positions
// (Workspace::contacts after a step), as line cells with their forces and friction states).
void write_snapshot(const std::string& path, const Model& model, const State& state,
                    const SnapshotGrains& grains = {}, const std::vector<Contact>& contacts = {});

// The XDMF index of every snapshot in out_dir/snapshots, written to out_dir/snapshots.xdmf
// (particles as vertex cells) and out_dir/snapshot_bonds.xdmf (bonds as line cells: broken
// flag and r_break class per cell; bonds across the periodic boundary are not drawn) and
// out_dir/snapshot_contacts.xdmf (touching unbonded pairs as line cells: normal force, friction
// force, friction limit and pair state per cell; the cells change from snapshot to snapshot).
// Rebuilt from the files themselves, so it survives resumes; unreadable files are left out.
void write_xdmf_index(const std::string& out_dir);
// Removes out_dir's snapshot files and their XDMF indexes (an earlier run's, before a fresh
// run in the same directory writes its own).
void remove_snapshots(const std::string& out_dir);

}  // namespace lsm::io
