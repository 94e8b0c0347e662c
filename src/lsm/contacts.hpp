// Unbonded contacts (docs/MODEL.md, "Units and interactions"): found only where they can occur —
// among particles on an open fault face or that lost a bond — with a Verlet list (cutoff r0 + skin)
// over those particles.
#pragma once

#include "lsm/lattice.hpp"
#include "lsm/workspace.hpp"

namespace lsm {

inline std::uint64_t pair_key(std::int32_t i, std::int32_t j) {
    return (static_cast<std::uint64_t>(static_cast<std::uint32_t>(i)) << 32) |
           static_cast<std::uint32_t>(j);
}

// Fills ws.contacts with every unbonded pair at r < r0 at the current positions, sorted by
// (i, j). The candidate list is rebuilt when a surface particle moved more than skin/2 since
// the last build or when bonds broke; the contact set does not depend on when that happened.
void update_contacts(const Model& m, const State& s, Workspace& ws);

}  // namespace lsm
