// Checkpoint and resume for every friction method (lsm, cundall, iterative, none) and both
// time-step policies (fixed, adaptive): a State written to an HDF5 checkpoint and read back
// continues in lockstep, digest for digest, with the uninterrupted run. And a test generated
// from for_each_state_field: each field (and each 8-byte word of the structured fields) zeroed
// or dropped at write time must make the resumed run differ from the uninterrupted one (or be
// refused), so that a field the checkpoint loses cannot go unnoticed, and a field added later
// is covered without editing this file.
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cstddef>
#include <cstring>
#include <filesystem>
#include <map>
#include <set>
#include <string>
#include <tuple>
#include <vector>

#include "checkpoint.hpp"
#include "files.hpp"
#include "lsm/digest.hpp"
#include "lsm/stepper.hpp"

using namespace lsm;
using namespace lsm::io;
namespace fs = std::filesystem;

namespace {

struct Combo {
    FrictionMethod method;
    DtPolicy policy;
    DtRule rule = DtRule::paper;  // adaptive only
    bool spring = false;          // the top plate driven through a machine spring
};

const Combo kCombos[] = {
    {FrictionMethod::lsm, DtPolicy::fixed},
    {FrictionMethod::lsm, DtPolicy::adaptive},
    {FrictionMethod::cundall, DtPolicy::fixed},
    {FrictionMethod::cundall, DtPolicy::adaptive},
    {FrictionMethod::iterative, DtPolicy::fixed},
    {FrictionMethod::iterative, DtPolicy::adaptive},
    {FrictionMethod::none, DtPolicy::fixed},
    {FrictionMethod::none, DtPolicy::adaptive},
    // The predictive rule's memory (quiet_time beside the paper's) through a checkpoint.
    {FrictionMethod::lsm, DtPolicy::adaptive, DtRule::predictive},
    {FrictionMethod::none, DtPolicy::adaptive, DtRule::predictive},
    // The machine spring's memory (the top plate's unwrapped displacement) through a
    // checkpoint, with the step fixed and varying (the predictive rule's redo replays steps).
    {FrictionMethod::lsm, DtPolicy::fixed, DtRule::paper, true},
    {FrictionMethod::lsm, DtPolicy::adaptive, DtRule::paper, true},
    {FrictionMethod::lsm, DtPolicy::adaptive, DtRule::predictive, true},
};

std::string combo_name(const Combo& c) {
    return std::string(to_string(c.method)) + "/" + to_string(c.policy) +
           (c.rule == DtRule::paper ? "" : std::string("/") + to_string(c.rule)) +
           (c.spring ? "/spring" : "");
}

// A small fault that is busy from the first steps: weak bonds break (bond_broken, E_f, new
// faces), the fast plates make the faces slip (friction memory, heat), and for the adaptive
// policy K and K' are scaled with the plate speed (as the defaults are with the paper's V) so
// that the step varies inside (dt_min, dt_max) and the rule's memory matters.
Params busy(const Combo& c) {
    Params p;
    p.geometry.nx = 16;
    p.geometry.block_rows = 6;
    p.material.r_break.block = 1.02;
    p.loading.sigma_n_mpa = 1470.0;
    p.loading.plate_speed_vp = 0.01;
    p.friction.method = c.method;
    p.time.policy = c.policy;
    p.time.dt = 0.1;
    // A spring of 0.048 per plate particle (Eq. 92): stretched by ~1 r0 under the sliding
    // fault's shear, so the plate's motion differs from the load point's by that much.
    if (c.spring) p.loading.machine_stiffness_mpa_per_r0 = 3000.0;
    if (c.policy == DtPolicy::adaptive) {
        const double V = p.loading.plate_speed_vp * model_vp();
        p.time.adaptive.K = 2.0 * V;
        p.time.adaptive.K_prime = 4.0 * V;
        p.time.adaptive.rule = c.rule;
        // A quiet spell in this busy scene is short: the stick step after 2 time units of it.
        p.time.adaptive.stick_after = 2.0;
    }
    return p;
}

constexpr int kBefore = 2500;  // steps before the checkpoint
constexpr int kAfter = 200;    // steps after it

fs::path temp_file(const std::string& name) {
    return fs::temp_directory_path() /
           ("lsm_resume_test_" + std::to_string(::getpid()) + "_" + name + ".h5");
}

// Writes `s` as a checkpoint and reads it back (the file path of a resume).
State through_file(const State& s, const Observables& obs, const std::string& tag) {
    const fs::path f = temp_file(tag);
    write_checkpoint(f.string(), s, obs, RunProgress{}, "name: busy\n",
                     nlohmann::json{{"name", "busy"}}, "abc");
    CheckpointData c = read_checkpoint(f.string());
    fs::remove(f);
    fs::remove(checksum_path(f.string()));
    return std::move(c.state);
}

// ---- the field list, and edits of one field (or one word of it) -----------------------

struct FieldInfo {
    std::string name;
    bool is_array = false;
    std::size_t words = 0;  // 8-byte words of a scalar field (0 for arrays)
};

struct Lister {
    std::vector<FieldInfo> fields;
    template <class T>
    void scalar(std::string_view name, T&) {
        static_assert(sizeof(T) % 8 == 0, "State scalars are 8-byte words");
        fields.push_back({std::string(name), false, sizeof(T) / 8});
    }
    template <class T>
    void array(std::string_view name, std::vector<T>&) {
        fields.push_back({std::string(name), true, 0});
    }
};

std::vector<FieldInfo> state_fields() {
    State s;
    Lister l;
    for_each_state_field(s, l);
    return l.fields;
}

// What an edit does to the named field: zero all of it, zero one word of a scalar, or drop an
// array (empty it). `changed` says whether the State differs from before.
struct Editor {
    enum Kind { zero, zero_word, drop } kind = zero;
    std::string target;
    std::size_t word = 0;
    bool changed = false;
    template <class T>
    void scalar(std::string_view name, T& v) {
        if (name != target) return;
        unsigned char* bytes = reinterpret_cast<unsigned char*>(&v);
        const std::size_t begin = kind == zero_word ? 8 * word : 0;
        const std::size_t end = kind == zero_word ? begin + 8 : sizeof(T);
        for (std::size_t b = begin; b < end; ++b) {
            changed = changed || bytes[b] != 0;
            bytes[b] = 0;
        }
    }
    template <class T>
    void array(std::string_view name, std::vector<T>& v) {
        if (name != target) return;
        if (kind == drop) {
            changed = !v.empty();
            v.clear();
            return;
        }
        for (T& e : v) {
            changed = changed || e != T{};
            e = T{};
        }
    }
};

// One checkpoint of a run: the State there, and the uninterrupted run's digests after each of
// the kAfter steps that follow.
struct Checkpoint {
    std::int64_t step = 0;
    State state;
    Observables obs;
    std::vector<std::string> digests;
};

// The checkpoints of one scene: at kBefore steps; for the adaptive policy also just before a
// step that is redone (there the rule's memory gamma_memory differs from the step taken, so
// losing it matters) and just before a step in which |v|max falls while above K (there the
// branch gamma2 is taken only if vmax_prev was kept).
struct Reference {
    Params params;
    std::vector<Checkpoint> checkpoints;
};

const Reference& reference(const Combo& c) {
    static std::map<std::tuple<int, int, int, bool>, Reference> cache;
    const auto key = std::make_tuple(static_cast<int>(c.method), static_cast<int>(c.policy),
                                     static_cast<int>(c.rule), c.spring);
    auto it = cache.find(key);
    if (it != cache.end()) return it->second;
    Reference r;
    r.params = busy(c);
    std::vector<std::int64_t> at = {kBefore};
    if (c.policy == DtPolicy::adaptive) {
        const AdaptiveParams& ap = r.params.time.adaptive;
        std::int64_t redo = -1, fall = -1, quiet = -1;
        // quiet: a step half way into a quiet spell that goes on to reach stick_after (so that
        // losing quiet_time there delays the stick step); half_quiet: the candidate
        std::int64_t half_quiet = -1;
        const bool predictive = c.rule == DtRule::predictive;
        Simulation probe(build_two_blocks(r.params));
        for (int k = 0; k < 2 * kBefore && (redo < 0 || fall < 0 || (predictive && quiet < 0));
             ++k) {
            const DtRecord before = probe.state().dt;
            probe.step();
            const DtRecord& after = probe.state().dt;
            const double v = probe.observables().vmax;
            if (predictive && quiet < 0) {
                if (after.quiet_time == 0.0)
                    half_quiet = -1;
                else if (half_quiet < 0 && after.quiet_time >= 0.5 * ap.stick_after)
                    half_quiet = k + 1;
                else if (half_quiet >= 0 && after.quiet_time >= ap.stick_after)
                    quiet = half_quiet;
            }
            if (after.redone != before.redone) {
                if (redo < 0) redo = k;
            } else if (fall < 0 && v < before.vmax_prev && v > ap.K && after.next > ap.dt_min &&
                       after.next < ap.dt_max) {
                fall = k;
            }
        }
        if (redo >= 0) at.push_back(redo);
        if (fall >= 0) at.push_back(fall);
        if (quiet >= 0 && quiet != redo && quiet != fall) at.push_back(quiet);
    }
    const std::int64_t last = *std::max_element(at.begin(), at.end());
    Simulation a(build_two_blocks(r.params));
    for (std::int64_t k = 0; k <= last + kAfter; ++k) {
        for (std::size_t q = 0; q < at.size(); ++q)
            if (at[q] == k) r.checkpoints.push_back({k, a.state(), a.observables(), {}});
        if (k == last + kAfter) break;
        a.step();
        for (Checkpoint& cp : r.checkpoints)
            if (k >= cp.step && k < cp.step + kAfter) cp.digests.push_back(state_digest(a.state()));
    }
    return cache.emplace(key, std::move(r)).first->second;
}

// Resumes from `s`: refused (set_state) or failed (NumericalFailure: the run stops loudly), else
// whether the final digest (kAfter steps on) differs from the uninterrupted run's.
enum class Outcome { same, differs, refused, failed };
Outcome resume_outcome(const Reference& r, const Checkpoint& cp, State s) {
    Simulation b(build_two_blocks(r.params));
    try {
        b.set_state(std::move(s));
    } catch (const InvalidState&) {
        return Outcome::refused;
    }
    try {
        for (int k = 0; k < kAfter; ++k) b.step();
    } catch (const NumericalFailure&) {
        return Outcome::failed;
    }
    return state_digest(b.state()) == cp.digests.back() ? Outcome::same : Outcome::differs;
}

}  // namespace

// Every method and policy: the scene exercises what its checkpoint must carry (broken bonds,
// friction memory, heat, a varying dt), and the resumed run stays on the uninterrupted one's
// digests step by step, from every checkpoint of the scene.
class ResumeEveryMethod : public ::testing::TestWithParam<Combo> {};

TEST_P(ResumeEveryMethod, LockstepDigestsAfterACheckpointFile) {
    const Combo c = GetParam();
    const Reference& r = reference(c);
    const auto main = std::find_if(r.checkpoints.begin(), r.checkpoints.end(),
                                   [](const Checkpoint& cp) { return cp.step == kBefore; });
    ASSERT_NE(main, r.checkpoints.end());
    const State& s = main->state;
    if (c.method != FrictionMethod::none) {
        // (Without friction the faces slide freely and no bond breaks; bond_broken is then
        // exercised by the other scenes.)
        ASSERT_GT(s.ledger.bonds_broken, 0) << "the scene should break bonds";
        ASSERT_GT(s.pairs.key.size(), 0u) << "the scene should hold friction memory";
        ASSERT_GT(s.friction.solves, 0);
        ASSERT_GT(s.ledger.E_h, 0.0);
    }
    if (c.method == FrictionMethod::cundall) {
        bool spring = false;
        for (double v : s.pairs.shear) spring = spring || v != 0.0;
        ASSERT_TRUE(spring) << "cundall springs should be loaded at the checkpoint";
    }
    if (c.policy == DtPolicy::adaptive) {
        ASSERT_LT(s.dt.min, s.dt.max) << "the step should have varied";
        if (c.rule == DtRule::paper) {
            ASSERT_EQ(r.checkpoints.size(), 3u)
                << "a redone step and a falling |v|max should occur";
            ASSERT_GT(s.dt.redone, 0);
        } else {  // the predictive rule rarely redoes: a falling |v|max at least
            ASSERT_GE(r.checkpoints.size(), 2u) << "a falling |v|max should occur";
        }
    }
    for (const Checkpoint& cp : r.checkpoints) {
        State restored = through_file(cp.state, cp.obs, "lockstep");
        ASSERT_EQ(state_digest(restored), state_digest(cp.state));
        Simulation b(build_two_blocks(r.params));  // a fresh Workspace, rebuilt from the State
        b.set_state(std::move(restored));
        for (int k = 0; k < kAfter; ++k) {
            b.step();
            ASSERT_EQ(state_digest(b.state()), cp.digests[static_cast<std::size_t>(k)])
                << combo_name(c) << ": diverged at step " << k << " after the resume at step "
                << cp.step;
        }
    }
}

INSTANTIATE_TEST_SUITE_P(AllMethodsAndPolicies, ResumeEveryMethod, ::testing::ValuesIn(kCombos),
                         [](const ::testing::TestParamInfo<Combo>& i) {
                             return std::string(to_string(i.param.method)) + "_" +
                                    to_string(i.param.policy) +
                                    (i.param.rule == DtRule::paper
                                         ? std::string()
                                         : std::string("_") + to_string(i.param.rule)) +
                                    (i.param.spring ? "_spring" : "");
                         });

namespace {
// Applies `e` at write time to every checkpoint of every scene where it changes the State.
// before(combo, checkpoint, digest read back) says whether to resume; the resume's outcome
// goes to after(combo, checkpoint, outcome).
template <class Before, class After>
int edited_checkpoints(const Editor& proto, const char* tag, Before&& before, After&& after) {
    int changed = 0;
    for (const Combo& c : kCombos) {
        const Reference& r = reference(c);
        for (const Checkpoint& cp : r.checkpoints) {
            Editor e = proto;
            State s = cp.state;
            for_each_state_field(s, e);
            if (!e.changed) continue;  // zero (empty) already: losing it cannot be seen here
            ++changed;
            State back = through_file(s, cp.obs, tag);  // edited at write time
            if (before(c, cp, state_digest(back)))
                after(c, cp, resume_outcome(r, cp, std::move(back)));
        }
    }
    return changed;
}
template <class Check>  // check(combo, checkpoint, outcome) at every edited checkpoint
int for_each_edited_checkpoint(const Editor& proto, const char* tag, Check&& check) {
    return edited_checkpoints(
        proto, tag, [](const Combo&, const Checkpoint&, const std::string&) { return true; },
        check);
}
}  // namespace

// Each State field zeroed at write time, at every checkpoint of every scene where it holds
// something non-zero: the resumed run must then end (kAfter steps later) in another State than
// the uninterrupted run, or be refused, or fail loudly. A field that is non-zero in no scene
// fails the test (choose a scene that exercises it). The (field, method) pairs where a value
// is provably overwritten before it is read are listed with the reason.
TEST(ResumeFields, ZeroingAnyFieldAtWriteTimeIsNoticed) {
    // Overwritten before read: the iterative method solves every pair afresh from f = 0 and
    // only reports its state and acceleration; cundall reads its spring (shear), never its
    // state or acceleration.
    const std::set<std::pair<std::string, FrictionMethod>> overwritten = {
        {"pairs_state", FrictionMethod::iterative},
        {"pairs_accel", FrictionMethod::iterative},
        {"pairs_state", FrictionMethod::cundall},
        {"pairs_accel", FrictionMethod::cundall},
    };
    // Not asserted either way: lsm's warm start reads only the sign of a sliding pair's last
    // acceleration, and without it takes -sign(free slip), the same guess unless the pair's
    // free slip reversed since the last half step; the active-set Newton then reaches the
    // same bits in the same number of iterations (so it is the case in these scenes).
    const std::set<std::pair<std::string, FrictionMethod>> warm_start = {
        {"pairs_accel", FrictionMethod::lsm},
    };
    for (const FieldInfo& f : state_fields()) {
        Editor e;
        e.kind = Editor::zero;
        e.target = f.name;
        int cundall_seen = 0;
        const int n = for_each_edited_checkpoint(
            e, "zero", [&](const Combo& c, const Checkpoint& cp, Outcome o) {
                if (c.method == FrictionMethod::cundall) ++cundall_seen;
                if (warm_start.count({f.name, c.method})) return;
                if (overwritten.count({f.name, c.method})) {
                    EXPECT_EQ(o, Outcome::same)
                        << f.name << " listed as overwritten before read for " << combo_name(c)
                        << " but it matters: remove it from the list";
                    return;
                }
                EXPECT_NE(o, Outcome::same)
                    << "State field " << f.name << " zeroed at write time: the " << combo_name(c)
                    << " run resumed at step " << cp.step << " ends as the uninterrupted one";
            });
        EXPECT_GT(n, 0) << "State field " << f.name
                        << " is zero at every checkpoint of every scene: no resume test can see "
                           "it lost; make a scene exercise it";
        // The bug of issue 22: cundall's spring memory lost at the checkpoint.
        if (f.name == "pairs_shear") {
            EXPECT_GE(cundall_seen, 2);
        }
    }
}

// The same word by word for the structured fields (ledger, friction counters, dt record):
// every 8-byte member that is non-zero at some checkpoint must change the resumed run's first
// digest (what the lockstep test compares) and, in at least one scene, its end. Listed below:
// running maxima, which any later step that reaches the old maximum again restores (the run's
// outputs are then the same; the first digest still differs).
TEST(ResumeFields, ZeroingAnyWordOfAStructuredFieldIsNoticed) {
    const std::set<std::pair<std::string, std::size_t>> running_maxima = {
        {"friction_counters", offsetof(FrictionCounters, newton_max) / 8},
        {"friction_counters", offsetof(FrictionCounters, largest_system) / 8},
        {"friction_counters", offsetof(FrictionCounters, max_kkt_residual) / 8},
        {"friction_counters", offsetof(FrictionCounters, max_slip_residual) / 8},
        {"dt_record", offsetof(DtRecord, max) / 8},
        {"dt_record", offsetof(DtRecord, max_precision_factor) / 8},
        {"ledger", offsetof(Ledger, max_abs_W) / 8},
        {"ledger", offsetof(Ledger, max_abs_imbalance) / 8},
        {"ledger", offsetof(Ledger, mu_f_max) / 8},
    };
    int words = 0;
    for (const FieldInfo& f : state_fields()) {
        if (f.is_array || f.words < 2) continue;
        for (std::size_t w = 0; w < f.words; ++w) {
            Editor e;
            e.kind = Editor::zero_word;
            e.target = f.name;
            e.word = w;
            int ends_differ = 0;
            const bool listed = running_maxima.count({f.name, w}) != 0;
            const int n = edited_checkpoints(
                e, "word",
                [&](const Combo&, const Checkpoint& cp, const std::string& digest) {
                    EXPECT_NE(digest, state_digest(cp.state))
                        << f.name << " word " << w
                        << " zeroed: the checkpoint's digest is the same";
                    return !listed && ends_differ == 0;  // one differing end is enough
                },
                [&](const Combo&, const Checkpoint&, Outcome o) {
                    ends_differ += o != Outcome::same;
                });
            if (n == 0) continue;  // zero at every checkpoint (a counter of a rare event)
            ++words;
            if (listed) continue;
            EXPECT_GT(ends_differ, 0) << f.name << " word " << w << " (byte offset " << 8 * w
                                      << ") zeroed at write time: every resumed run ends as the "
                                         "uninterrupted one";
        }
    }
    EXPECT_GT(words, 0);
}

// Dropping an array (writing it empty) must be refused at resume.
TEST(ResumeFields, DroppingAnyArrayAtWriteTimeIsRefused) {
    for (const FieldInfo& f : state_fields()) {
        if (!f.is_array) continue;
        Editor e;
        e.kind = Editor::drop;
        e.target = f.name;
        const int n = for_each_edited_checkpoint(
            e, "drop", [&](const Combo& c, const Checkpoint& cp, Outcome o) {
                EXPECT_EQ(o, Outcome::refused)
                    << f.name << " dropped at write time: the " << combo_name(c)
                    << " resume at step " << cp.step << " accepted it";
            });
        EXPECT_GT(n, 0) << f.name << " is empty at every checkpoint of every scene";
    }
}

// A loading schedule is a function of the model time alone (lsm::load_at), so a run resumed
// before a segment boundary crosses it, and the ramp after it, exactly as the uninterrupted run
// does: a speed step up, a hold, reversed shear and a normal-stress step, for both policies,
// with the plates prescribed and with the top plate on a machine spring (whose load point's
// displacement, lsm::load_point_displacement, is a function of the model time too).
TEST(ResumeSchedule, AcrossSegmentBoundariesBitExact) {
    for (bool spring : {false, true})
        for (DtPolicy policy : {DtPolicy::fixed, DtPolicy::adaptive}) {
            SCOPED_TRACE(std::string(to_string(policy)) + (spring ? " spring" : ""));
            Params p = busy({FrictionMethod::lsm, policy, DtRule::paper, spring});
            const double V = p.loading.plate_speed_vp;
            // Where the run is at the checkpoint: the same before the first boundary whatever
            // follows it (a one-segment schedule there is the constant run).
            Simulation probe(build_two_blocks(p));
            for (int k = 0; k < kBefore; ++k) probe.step();
            const double t_cp = probe.state().time;
            p.loading.schedule = {{t_cp + 2.0, V, kInherit},  // boundaries 2, 4, 6 after the cut
                                  {2.0, 2.0 * V, kInherit},
                                  {2.0, 0.0, 0.5 * p.loading.sigma_n_mpa},
                                  {50.0, -V, kInherit}};
            p.loading.schedule_ramp = 0.5;
            Simulation a(build_two_blocks(p));
            for (int k = 0; k < kBefore; ++k) a.step();
            ASSERT_EQ(a.state().time, t_cp);
            State restored = through_file(a.state(), a.observables(), "schedule");
            Simulation b(build_two_blocks(p));
            b.set_state(std::move(restored));
            const int after = 4 * kAfter;  // > 8 time units even at dt_min = 0.04 (adaptive)
            for (int k = 0; k < after; ++k) {
                a.step();
                b.step();
                ASSERT_EQ(state_digest(a.state()), state_digest(b.state())) << "step " << k;
            }
            ASSERT_GT(a.state().time, t_cp + 6.5);  // every boundary and ramp crossed
            EXPECT_EQ(load_at(p.loading, a.state().time).segment, 3);
        }
}

// The top plate's unwrapped displacement is what the machine spring reads (its extension is the
// load point's displacement minus it): moved by 1e-6 r0 at write time, the resumed spring run
// moves its particles elsewhere (zeroed, the spring would snap by the plate's whole travel and
// the run blow up); without a spring it is a record only, and the particles move the same.
// (ZeroingAnyFieldAtWriteTimeIsNoticed sees its loss in the digest in every scene: this test
// says which scenes depend on it.)
TEST(ResumeFields, TopPlateShiftDrivesTheSpringOnly) {
    for (bool spring : {false, true}) {
        SCOPED_TRACE(spring ? "spring" : "prescribed");
        const Reference& r =
            reference({FrictionMethod::lsm, DtPolicy::fixed, DtRule::paper, spring});
        const Checkpoint& cp = r.checkpoints.front();
        ASSERT_GT(std::abs(cp.state.top_plate_shift), 1.0);  // the plate moved by > r0
        auto run_from = [&](double shift) {
            State s = through_file(cp.state, cp.obs, "shift");
            s.top_plate_shift = shift;
            Simulation b(build_two_blocks(r.params));
            b.set_state(std::move(s));
            for (int k = 0; k < kAfter; ++k) b.step();
            return b.state().x;
        };
        const bool same =
            run_from(cp.state.top_plate_shift) == run_from(cp.state.top_plate_shift + 1e-6);
        EXPECT_EQ(same, !spring);
    }
}

// The predictive rule's redo (stepper.cpp, roll_back_step) returns to an older State and replays
// the steps since (stepper.hpp: the return point is taken every few steps only). The replay must
// leave no trace: a run set to its own State before every step (set_state forgets the return
// point, so each step's start is copied and no redo replays) must stay on the same digests,
// step for step. redo_fraction 1 redoes whenever the end asks for less than the step used, as
// the paper's rule, so this busy scene redoes often and at varied spacings.
TEST(ResumePredictiveRedo, ReplayFromAnOlderReturnPointIsBitExact) {
    Params p = busy({FrictionMethod::lsm, DtPolicy::adaptive, DtRule::predictive});
    p.time.adaptive.redo_fraction = 1.0;
    Simulation a(build_two_blocks(p));
    Simulation b(build_two_blocks(p));
    int redone = 0, replayed = 0;  // replayed: redone at least 2 steps after the last redo
    std::int64_t last_redo = -100;
    for (int k = 0; k < 3000; ++k) {
        const std::int64_t before = a.state().dt.redone;
        a.step();
        b.set_state(State(b.state()));
        b.step();
        ASSERT_EQ(state_digest(a.state()), state_digest(b.state())) << "diverged at step " << k;
        if (a.state().dt.redone != before) {
            ++redone;
            if (k - last_redo >= 2) ++replayed;
            last_redo = k;
        }
    }
    // Checks that the scene exercised the replay (not a physical bound): redos at spacings
    // of 2 steps and more go back past the step's start.
    EXPECT_GT(redone, 10);
    EXPECT_GT(replayed, 5);
}
