// Model: everything fixed once the lattice is built (topology, r_break classes, converted
// parameters). Never written during a run; rebuilt bit for bit from the same Params.
#pragma once

#include <cstdint>
#include <vector>

#include "lsm/params.hpp"

namespace lsm {

enum class ParticleKind : std::uint8_t { free = 0, top_plate = 1, bottom_plate = 2 };

// Where a particle belongs (docs/MODEL.md, "Grains, gouge and rough faults"): the lower block (with
// the bottom plate), the gouge layer, or the upper block (with the top plate).
enum class Region : std::uint8_t { lower_block = 0, gouge = 1, upper_block = 2 };

// Bond classes: the index of a bond's r_break in Model::r_break_of_class.
enum BondClass : std::uint8_t {
    kBondBlock = 0,          // inside a block
    kBondGrain = 1,          // inside a gouge grain
    kBondBetweenGrains = 2,  // between two gouge grains
    kBondGougeBlock = 3,     // between a gouge grain and a block
    kBondClasses = 4
};

// Grain shapes of the gouge (paper: "Grains and particles"); `single` is a lone lattice site
// that no shape could cover when the layer was tiled.
enum class GrainShape : std::uint8_t {
    triangle = 0,           // 3 particles
    diamond = 1,            // 4
    hexagon = 2,            // 7
    elongated_hexagon = 3,  // 10
    single = 4              // 1
};
inline constexpr int kGrainShapes = 5;
// Particles in a grain of each shape.
inline constexpr int grain_size(GrainShape s) {
    constexpr int sizes[kGrainShapes] = {3, 4, 7, 10, 1};
    return sizes[static_cast<int>(s)];
}

// One grain of the gouge.
struct Grain {
    GrainShape shape = GrainShape::single;
};

// A bond of the lattice (Eq. 6 while intact; Eq. 2: breaks forever once r > r_break).
struct Bond {
    std::int32_t i = 0;  // i < j
    std::int32_t j = 0;
    std::uint8_t break_class = 0;  // index into Model::r_break_of_class
};

// One entry of a particle's bond list: the bond and the particle at its other end.
struct BondSlot {
    std::int32_t other = 0;
    std::int32_t bond = 0;
};

struct Model {
    Params params;

    // Lattice (docs/MODEL.md, "Units and interactions"): rows along x, stacked in z, row spacing
    // sqrt(3)/2 r0, odd rows shifted by r0/2; periodic along x with length nx r0 (minimum image).
    int nx = 0;
    int nrows = 0;
    int n = 0;  // particles
    double length_x = 0.0;
    bool periodic_x = true;
    double row_spacing = 0.0;

    // Converted loading (Eq. 92) and plate kinematics (Fig. 6).
    double normal_force = 0.0;  // F_n per edge particle, model units
    double plate_speed = 0.0;   // V, model units (top +V, bottom -V), at t = 0
    // Smallest sigma_n of the loading schedule over its first (exactly 1 without one): scales
    // the loaded rule's threshold (normal_load_reached).
    double smallest_load_ratio = 1.0;
    // Machine spring (docs/MODEL.md, "Machine stiffness"): force per top plate particle per r0
    // of extension, model units (loading.machine_stiffness_mpa_per_r0 by Eq. 92); +infinity:
    // none, the top plate's x motion is prescribed.
    double machine_stiffness = kRigidMachine;
    bool compliant_machine() const { return machine_stiffness < kRigidMachine; }

    // Material, model units (k = M = r0 = 1).
    double k = 1.0;
    double mass = 1.0;
    double r0 = 1.0;
    // mu (Eq. 10) and nu (Eq. 9) have one home, the parameters; these read them.
    double mu() const { return params.material.mu; }
    double viscosity() const { return params.material.viscosity; }

    std::vector<ParticleKind> kind;           // per particle
    std::vector<Region> region;               // per particle
    std::vector<std::int32_t> grain;          // per particle: index into grains, -1 outside gouge
    std::vector<Grain> grains;                // the gouge's grains, in tiling order
    std::vector<std::int32_t> lower_face;     // block particles next to the other region: the
    std::vector<std::int32_t> upper_face;     //   fault's faces (fault slip), ascending
    std::vector<double> fault_profile_lower;  // per column: height of the lower interface
    std::vector<double> fault_profile_upper;  //   and the upper one about their mean lines, r0
    std::vector<std::int32_t> top_plate;      // indices of the top plate row, ascending
    std::vector<std::int32_t> bottom_plate;   // indices of the bottom plate row, ascending
    std::vector<std::int32_t> free_particles;

    std::vector<Bond> bonds;
    std::vector<std::int32_t> bond_i, bond_j;   // the same, as arrays (vectorised force pass)
    std::vector<double> r_break_of_class;       // kUnbreakable for "unbreakable"
    std::vector<std::int32_t> breakable_bonds;  // bonds with a finite r_break only
    std::vector<std::int32_t> slot_begin;       // CSR: bonds of particle p are
    std::vector<BondSlot> slots;                //   slots[slot_begin[p] .. slot_begin[p+1])

    // Particles with a lattice neighbour they are not bonded to from the start (the faces of
    // the fault). Only such particles, and those that lose a bond, can touch unbonded.
    std::vector<std::uint8_t> open_face;
};

}  // namespace lsm
