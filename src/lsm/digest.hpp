// Bit-exact digest of a State: SHA-256 over every field of for_each_state_field, in order,
// each preceded by its name and byte length. Two runs with equal digests have equal futures.
#pragma once

#include <string>
#include <string_view>

#include "lsm/state.hpp"

namespace lsm {

std::string state_digest(const State& s);  // lowercase hex

// SHA-256 of a byte string, lowercase hex.
std::string sha256_hex(std::string_view bytes);

}  // namespace lsm
