// Checkpoints: a State written and read back continues bit for bit (lockstep digests every
// step, with friction active and after bonds broke); damaged files are refused.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>

#include "checkpoint.hpp"
#include "files.hpp"
#include "lsm/digest.hpp"
#include "lsm/stepper.hpp"

using namespace lsm;
using namespace lsm::io;
namespace fs = std::filesystem;

// Under AddressSanitizer an allocation beyond its limit aborts the process; without it malloc
// returns null and new throws, which is what a damaged size does in HDF5's metadata cache and
// in the reader (DamageBehindARewrittenChecksumIsRefusedNotACrash): keep the allocator's own
// behaviour. (Read only by the sanitizer's runtime; unused in other builds.)
extern "C" const char* __asan_default_options() {
    return "allocator_may_return_null=1";
}
// HDF5 keeps a few of its own blocks (~1.7 kB for the 256 damaged files) when it gives up on a
// damaged file; ours, and any leak with no HDF5 frame, are still reported.
extern "C" const char* __lsan_default_suppressions() {
    return "leak:libhdf5_serial.so\n";
}

namespace {

Params busy_fault() {
    Params p;
    p.geometry.nx = 16;
    p.geometry.block_rows = 6;
    p.material.r_break.block = 1.02;  // weak: bonds break early
    p.loading.sigma_n_mpa = 1470.0;
    p.loading.plate_speed_vp = 0.01;
    p.friction.method = FrictionMethod::lsm;
    p.time.dt = 0.1;
    return p;
}

fs::path temp_file(const std::string& name) {
    return fs::temp_directory_path() / ("lsm_ckpt_test_" + std::to_string(::getpid()) + "_" + name);
}

}  // namespace

TEST(Checkpoint, LockstepRoundTripIsBitExact) {
    const Params p = busy_fault();
    Simulation a(build_two_blocks(p));
    for (int k = 0; k < 3000; ++k) a.step();
    ASSERT_GT(a.state().ledger.bonds_broken, 0) << "the test wants broken bonds";
    ASSERT_GT(a.state().pairs.key.size(), 0u) << "the test wants friction memory";
    ASSERT_GT(a.state().friction.solves, 0);

    RunProgress prog;
    prog.series.append(a, prog.grains.motion);
    prog.next_sample = 123.0;
    const fs::path f = temp_file("rt.h5");
    write_checkpoint(f.string(), a.state(), a.observables(), prog, "name: busy\n",
                     nlohmann::json{{"name", "busy"}}, "abc");
    CheckpointData c = read_checkpoint(f.string());
    fs::remove(f);
    EXPECT_EQ(state_digest(c.state), state_digest(a.state()));
    EXPECT_EQ(c.progress.next_sample, 123.0);
    EXPECT_EQ(c.progress.series.size(), 1u);

    Simulation b(build_two_blocks(p));  // a fresh Workspace: contact lists, KLU, all rebuilt
    b.set_state(std::move(c.state));
    for (int k = 0; k < 2000; ++k) {
        a.step();
        b.step();
        ASSERT_EQ(state_digest(a.state()), state_digest(b.state())) << "diverged at step " << k;
    }
    EXPECT_GT(b.state().friction.solves, 0);
}

TEST(Checkpoint, DamagedOrTruncatedFilesAreRefused) {
    Simulation a(build_two_blocks(busy_fault()));
    for (int k = 0; k < 200; ++k) a.step();
    RunProgress prog;
    const fs::path f = temp_file("dmg.h5");
    write_checkpoint(f.string(), a.state(), a.observables(), prog, "", nlohmann::json::object(),
                     "");
    const auto size = fs::file_size(f);
    std::string bytes(size, '\0');
    {
        std::ifstream in(f, std::ios::binary);
        in.read(bytes.data(), static_cast<std::streamsize>(size));
    }
    // Truncated (a write cut short): not even an HDF5 file any more, or missing objects.
    {
        std::ofstream out(f, std::ios::binary | std::ios::trunc);
        out.write(bytes.data(), static_cast<std::streamsize>(size / 2));
    }
    EXPECT_THROW(read_checkpoint(f.string()), CheckpointError);
    // One position value altered in place: the digest catches it. Find the dataset's bytes by
    // the value of x[5] (a distinctive double) and flip one bit of it.
    const double x5 = a.state().x[5];
    std::string mod = bytes;
    const auto at = mod.find(std::string(reinterpret_cast<const char*>(&x5), sizeof x5));
    ASSERT_NE(at, std::string::npos);
    mod[at] = static_cast<char>(mod[at] ^ 1);
    {
        std::ofstream out(f, std::ios::binary | std::ios::trunc);
        out.write(mod.data(), static_cast<std::streamsize>(mod.size()));
    }
    // First line of defence: the whole-file checksum, checked before HDF5 reads a byte.
    try {
        read_checkpoint(f.string());
        ADD_FAILURE() << "altered checkpoint accepted";
    } catch (const CheckpointError& e) {
        EXPECT_NE(std::string(e.what()).find("checksum mismatch"), std::string::npos) << e.what();
    }
    // Second: a file whose checksum matches its (altered) bytes, as if the bit had flipped
    // before the checksum was taken; the State digest catches it.
    const std::string sum_path = checksum_path(f.string());
    std::string good_sum;
    {
        std::ifstream in(sum_path);
        in >> good_sum;
    }
    {
        std::ofstream out(sum_path, std::ios::trunc);
        out << sha256_hex(mod) << "\n";
    }
    try {
        read_checkpoint(f.string());
        ADD_FAILURE() << "altered checkpoint accepted";
    } catch (const CheckpointError& e) {
        EXPECT_NE(std::string(e.what()).find("digest"), std::string::npos) << e.what();
    }
    {
        std::ofstream out(sum_path, std::ios::trunc);
        out << good_sum << "\n";
    }
    // The intact bytes still load.
    {
        std::ofstream out(f, std::ios::binary | std::ios::trunc);
        out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
    }
    EXPECT_NO_THROW(read_checkpoint(f.string()));
    // A file without its checksum (a crash between the two renames) is refused.
    fs::remove(sum_path);
    try {
        read_checkpoint(f.string());
        ADD_FAILURE() << "checkpoint without checksum accepted";
    } catch (const CheckpointError& e) {
        EXPECT_NE(std::string(e.what()).find("no valid checksum"), std::string::npos) << e.what();
    }
    fs::remove(f);
    EXPECT_THROW(read_checkpoint(f.string()), CheckpointError);  // missing
}

// Damage behind a rewritten checksum (as if the bytes changed before the checksum was taken)
// reaches HDF5's parser. A variable-length string's global-heap entry carries a size HDF5
// trusts: one damaged size there made the reader run off the heap and crash. Format 5 writes
// no variable-length string, so the file holds no global heap at all, and any damage is
// refused or harmless. 256 seeded damages of 1 to 16 bytes each, over the whole file.
TEST(Checkpoint, DamageBehindARewrittenChecksumIsRefusedNotACrash) {
    Simulation a(build_two_blocks(busy_fault()));
    for (int k = 0; k < 200; ++k) a.step();
    RunProgress prog;
    prog.warnings = {"a warning"};
    const fs::path f = temp_file("heap.h5");
    write_checkpoint(f.string(), a.state(), a.observables(), prog, "name: busy\n",
                     nlohmann::json{{"name", "busy"}}, "abc");
    std::string bytes(fs::file_size(f), '\0');
    {
        std::ifstream in(f, std::ios::binary);
        in.read(bytes.data(), static_cast<std::streamsize>(bytes.size()));
    }
    EXPECT_EQ(bytes.find("GCOL"), std::string::npos) << "a global heap (variable-length data)";
    std::uint64_t rng = 12345;
    const auto next = [&rng] {  // splitmix64
        std::uint64_t z = (rng += 0x9E3779B97F4A7C15ull);
        z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
        z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
        return z ^ (z >> 31);
    };
    int refused = 0;
    for (int trial = 0; trial < 256; ++trial) {
        std::string mod = bytes;
        const std::size_t at = next() % mod.size(), len = 1 + next() % 16;
        for (std::size_t k = at; k < std::min(mod.size(), at + len); ++k)
            mod[k] = static_cast<char>(next() & 0xff);
        {
            std::ofstream out(f, std::ios::binary | std::ios::trunc);
            out.write(mod.data(), static_cast<std::streamsize>(mod.size()));
        }
        {
            std::ofstream out(checksum_path(f.string()), std::ios::trunc);
            out << sha256_hex(mod) << "\n";
        }
        try {
            (void)read_checkpoint(f.string());
        } catch (const CheckpointError&) {
            ++refused;
        }
    }
    EXPECT_GT(refused, 128) << "most damages must be found";
    fs::remove(f);
    fs::remove(checksum_path(f.string()));
}

TEST(Checkpoint, AtomicWriteLeavesNoTemporaryAndReplacesStale) {
    Simulation a(build_two_blocks(busy_fault()));
    a.step();
    const fs::path f = temp_file("atomic.h5");
    {
        std::ofstream out(f);
        out << "stale, not HDF5";
    }
    write_checkpoint(f.string(), a.state(), a.observables(), RunProgress{}, "",
                     nlohmann::json::object(), "");
    EXPECT_NO_THROW(read_checkpoint(f.string()));
    for (const auto& e : fs::directory_iterator(f.parent_path()))
        EXPECT_EQ(e.path().filename().string().find(f.filename().string() + ".tmp"),
                  std::string::npos);
    fs::remove(f);
}

// Behind the checksum: a file whose bytes and digests match can still hold a State that is not
// this model's (a program defect, or a file assembled by hand). Each edit below breaks one
// invariant the step relies on or every produced State keeps; each must be refused by name,
// by state_mismatch (what resume asks first) and by set_state.
TEST(Checkpoint, StateThatDoesNotFitTheModelIsRefused) {
    const Params p = busy_fault();
    Simulation a(build_two_blocks(p));
    for (int k = 0; k < 3000; ++k) a.step();
    const State good = a.state();
    ASSERT_GT(good.ledger.bonds_broken, 0);
    ASSERT_GT(good.pairs.key.size(), 1u);
    const Model& m = a.model();
    EXPECT_EQ(state_mismatch(m, good), "");

    struct Edit {
        const char* reason;  // a word the refusal must contain
        void (*apply)(State&, const Model&);
    };
    const Edit edits[] = {
        {"one entry per particle", [](State& s, const Model&) { s.x.pop_back(); }},
        // (found by fuzz_state: a step count of 2^63 - 1 overflowed the next step's number)
        {"beyond any run",
         [](State& s, const Model&) { s.step = std::numeric_limits<std::int64_t>::max(); }},
        {"one entry per bond", [](State& s, const Model&) { s.bond_broken.push_back(0); }},
        {"not finite", [](State& s, const Model&) { s.vz[3] = std::nan(""); }},
        {"outside [0, length_x)", [](State& s, const Model& mm) { s.x[0] = mm.length_x; }},
        {"not rigid",
         [](State& s, const Model& mm) { s.z[static_cast<std::size_t>(mm.top_plate[1])] += 1e-9; }},
        {"slab height",
         [](State& s, const Model& mm) {
             s.z[static_cast<std::size_t>(mm.free_particles[0])] = 1e12;
         }},
        {"max_speed",
         [](State& s, const Model& mm) {
             s.vx[static_cast<std::size_t>(mm.free_particles[0])] =
                 2.0 * mm.params.limits.max_speed;
         }},
        {"0 and 1", [](State& s, const Model&) { s.bond_broken[0] = 7; }},
        {"bonds_broken disagrees", [](State& s, const Model&) { s.ledger.bonds_broken += 1; }},
        {"differ in length", [](State& s, const Model&) { s.pairs.shear.pop_back(); }},
        {"not sorted", [](State& s, const Model&) { std::swap(s.pairs.key[0], s.pairs.key[1]); }},
        {"do not exist",
         [](State& s, const Model& mm) {
             s.pairs.key.back() = (std::uint64_t{1} << 32) | static_cast<std::uint64_t>(mm.n);
         }},
        {"unknown state", [](State& s, const Model&) { s.pairs.state[0] = 9; }},
        {"fixed dt", [](State& s, const Model&) { s.dt.next *= 2.0; }},
        {"ledger", [](State& s, const Model&) { s.ledger.E_h = INFINITY; }},
    };
    for (const Edit& e : edits) {
        SCOPED_TRACE(e.reason);
        State s = good;
        e.apply(s, m);
        EXPECT_NE(state_mismatch(m, s).find(e.reason), std::string::npos) << state_mismatch(m, s);
        Simulation b(build_two_blocks(p));
        EXPECT_THROW(b.set_state(s), InvalidState);
    }

    // Such a State passes the file's own checks (its digest is computed from it) — which is
    // why resume asks state_mismatch before set_state.
    State bad = good;
    bad.pairs.state[0] = 9;
    const fs::path f = temp_file("misfit.h5");
    write_checkpoint(f.string(), bad, a.observables(), RunProgress{}, "", nlohmann::json::object(),
                     "");
    CheckpointData c = read_checkpoint(f.string());
    fs::remove(f);
    fs::remove(f.string() + ".sha256");
    EXPECT_NE(state_mismatch(m, c.state), "");
}
