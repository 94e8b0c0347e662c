// libFuzzer target for what resume does behind the checkpoint checksum: a State that the file
// checks let through (its bytes and digests match) but that was edited — by a program defect
// or by hand — is either refused by state_mismatch() with a reason, or stepped without a
// crash, sanitizer report or uncaught exception (a NumericalFailure, the blow-up stop, is an
// allowed outcome). set_state must agree with state_mismatch. HDF5 is not involved: the
// checksum keeps unverified bytes away from it (fuzz_checkpoint), so the State is what is left.
//
// Input: a list of 11-byte edits applied to a real State (two blocks of 16 x 6 with breaking
// bonds, lsm friction and adaptive dt, after 1,500 steps):
//   byte 0: field (for_each_state_field order, modulo their count) and operation;
//   bytes 1-2: element index or byte offset; bytes 3-10: payload.
// Operations on arrays: overwrite an element with the payload, nudge it (a small signed step,
// so that plausible States are explored too), resize, erase an element. On the fixed-layout
// fields (counters, dt record, ledger, step, time): overwrite bytes.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <string_view>
#include <type_traits>

#include "lsm/stepper.hpp"

namespace {

constexpr int kFields = 15;  // for_each_state_field

struct Edit {
    int field = 0, op = 0;
    std::size_t index = 0;
    std::uint8_t payload[8] = {};
};

struct Editor {
    const Edit& e;
    int k = 0;
    template <class T>
    void scalar(std::string_view, T& v) {
        if (k++ != e.field) return;
        auto* bytes = reinterpret_cast<std::uint8_t*>(&v);
        const std::size_t at = e.index % sizeof v;
        std::memcpy(bytes + at, e.payload, std::min(sizeof e.payload, sizeof v - at));
    }
    template <class T>
    void array(std::string_view, std::vector<T>& v) {
        if (k++ != e.field) return;
        static_assert(sizeof(T) <= 8);
        switch (e.op) {
            case 0:  // overwrite
                if (!v.empty()) std::memcpy(&v[e.index % v.size()], e.payload, sizeof(T));
                break;
            case 1:  // nudge
                if (!v.empty()) {
                    const auto step = static_cast<std::int8_t>(e.payload[0]);
                    T& a = v[e.index % v.size()];
                    if constexpr (std::is_floating_point_v<T>)
                        a += static_cast<T>(step) * 1e-3;
                    else
                        a = static_cast<T>(a + static_cast<T>(step));
                }
                break;
            case 2:  // resize, to at most twice the length plus one
                v.resize(e.index % (2 * v.size() + 2));
                break;
            default:  // erase one element
                if (!v.empty())
                    v.erase(v.begin() + static_cast<std::ptrdiff_t>(e.index % v.size()));
                break;
        }
    }
};

lsm::Params fuzz_scene() {
    lsm::Params p;
    p.geometry.nx = 16;
    p.geometry.block_rows = 6;
    p.material.r_break.block = 1.02;  // weak: bonds break early, friction pairs appear
    p.loading.sigma_n_mpa = 1470.0;
    p.loading.plate_speed_vp = 0.01;
    p.friction.method = lsm::FrictionMethod::lsm;
    p.time.policy = lsm::DtPolicy::adaptive;
    p.time.dt = 0.1;
    return p;
}

struct Base {
    lsm::Simulation sim{lsm::build_two_blocks(fuzz_scene())};
    lsm::State state;
    Base() {
        for (int k = 0; k < 1500; ++k) sim.step();
        state = sim.state();
        // The unedited State must fit, or the target tests nothing.
        if (!lsm::state_mismatch(sim.model(), state).empty() || state.pairs.key.empty() ||
            state.ledger.bonds_broken == 0)
            std::abort();
    }
};

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    static Base base;
    lsm::State s = base.state;
    for (std::size_t at = 0; at + 11 <= size; at += 11) {
        Edit e;
        e.field = data[at] % kFields;
        e.op = (data[at] / kFields) % 4;
        e.index =
            static_cast<std::size_t>(data[at + 1]) | (static_cast<std::size_t>(data[at + 2]) << 8);
        std::memcpy(e.payload, data + at + 3, 8);
        lsm::for_each_state_field(s, Editor{e});
    }
    const bool fits = lsm::state_mismatch(base.sim.model(), s).empty();
    try {
        base.sim.set_state(s);
    } catch (const lsm::InvalidState&) {
        if (fits) std::abort();  // set_state refused what state_mismatch accepts
        return 0;
    }
    if (!fits) std::abort();  // set_state accepted what state_mismatch refuses
    try {
        for (int k = 0; k < 3; ++k) base.sim.step();
    } catch (const lsm::NumericalFailure&) {
        // the blow-up stop: an allowed outcome
    }
    return 0;
}
