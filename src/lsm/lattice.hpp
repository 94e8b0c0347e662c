// Lattice builder: Params -> Model (topology, fixed) + the initial State.
#pragma once

#include <vector>

#include "lsm/model.hpp"
#include "lsm/state.hpp"

namespace lsm {

struct Scene {
    Model model;
    State state;
};

// Minimum-image separation along x (docs/MODEL.md, "Units and interactions": periodic x). dx = x_b
// - x_a on input.
inline double min_image(const Model& m, double dx) {
    if (!m.periodic_x) return dx;
    if (dx > 0.5 * m.length_x) return dx - m.length_x;
    if (dx < -0.5 * m.length_x) return dx + m.length_x;
    return dx;
}

// Two blocks of nx x block_rows particles (Fig. 6/8): the lower block holds rows
// [0, block_rows), the upper block rows [block_rows, 2 block_rows); no bonds cross the flat
// fault between them, so the fault faces are a row each (height variation (1 - sqrt3/2) r0).
// Row 0 is the bottom plate, the last row the top plate.
Scene build_two_blocks(const Params& p);

// The general regular lattice behind build_two_blocks: nrows rows of nx particles; no bonds
// between rows fault_row - 1 and fault_row (fault_row <= 0: no fault); the first and last
// rows are rigid plates when `plates` is set; periodic along x when `periodic_x`.
struct LatticeSpec {
    int nx = 0;
    int nrows = 0;
    int fault_row = 0;
    bool plates = true;
    bool periodic_x = true;
};
Scene build_lattice(const Params& p, const LatticeSpec& spec);

// A scene from explicit particles and bonds (tests, special set-ups). Bonds must have i < j.
// length_x <= 0 means not periodic.
Scene build_custom(const Params& p, double length_x, std::vector<double> x, std::vector<double> z,
                   std::vector<ParticleKind> kind, std::vector<Bond> bonds,
                   std::vector<std::uint8_t> open_face);

}  // namespace lsm
