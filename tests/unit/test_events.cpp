// The step-level event detector (runner/events.hpp) on synthetic records: a clean slip is one
// event with its figures, ringing after it or in a stick phase is none, and a slip that straddles
// a checkpoint (detector written and read back mid-event) is catalogued as without one.
#include <gtest/gtest.h>

#include <cstring>
#include <filesystem>
#include <vector>

#include "checkpoint.hpp"
#include "events.hpp"
#include "lsm/stepper.hpp"

using namespace lsm;
using namespace lsm::io;
namespace fs = std::filesystem;

namespace {

// Plates at V = 0.005: the fault is loaded at 2V = 0.01 (EventRule::of's thresholds: onset at
// 2V, end below V with |v|max at most 2V; r0 = 1).
EventRule rule() {
    EventRule r;
    r.onset_rate = 0.01;
    r.end_rate = 0.005;
    r.quiet_speed = 0.01;
    r.min_slip = kMinSlipFraction;
    r.heat_required = true;
    return r;
}

// Builds a record stream step by step (dt = 1): slip rate, mu_f change, heat, E_ke and vmax.
struct Stream {
    std::vector<StepRecord> rec;
    StepRecord cur{0.0, 1.0, 0.0, 0.0, 0.01, 0.005, 0.0, 1, {}};
    Stream() { rec.push_back(cur); }
    void step(double rate, double dmu, double heat, double eke, double vmax, double eth = 0.1) {
        cur.t += 1.0;
        cur.slip += rate;
        cur.mu_f += dmu;
        cur.E_h += heat;
        cur.E_th += eth;
        cur.E_ke = eke;
        cur.vmax = vmax;
        rec.push_back(cur);
    }
    void stick(int n) {  // elastic loading: mu_f rises, the fault creeps at 1e-3 of 2V
        for (int k = 0; k < n; ++k) step(1e-5, 0.01, 0.0, 0.01, 0.005);
    }
    void slip() {  // 10 steps at 10x the loading rate: slip 1, mu_f falls by 1.5, heat 0.3
        for (int k = 0; k < 10; ++k)
            step(0.1, -0.15, 0.03, 0.01 + 0.1 * (k < 5 ? k + 1 : 10 - k), 5.0);
    }
    void ringing(int n) {  // the faces swing back and forth at 3 x 2V, |v|max 2 x 2V, no heat
        for (int k = 0; k < n; ++k)
            step(k % 2 ? -0.03 : 0.03, k % 2 ? -0.05 : 0.05, 0.0, 0.02, 0.02);
    }
};

std::vector<SlipEvent> detect(const std::vector<StepRecord>& rec) {
    EventDetector d;
    for (const StepRecord& r : rec) d.observe(rule(), r);
    return d.events();
}

}  // namespace

TEST(Events, CleanSlipIsOneEventWithItsFigures) {
    Stream s;
    s.stick(100);  // mu_f 1 -> 2
    s.slip();
    s.stick(50);
    const auto ev = detect(s.rec);
    ASSERT_EQ(ev.size(), 1u);
    const SlipEvent& e = ev[0];
    // Onset: the record before the first fast step (t = 100); end: the first slow, quiet step.
    EXPECT_DOUBLE_EQ(e.t_start, 100.0);
    EXPECT_DOUBLE_EQ(e.t_end, 111.0);
    EXPECT_NEAR(e.mu_peak, 2.0, 1e-12);
    EXPECT_DOUBLE_EQ(e.t_peak, 100.0);
    EXPECT_NEAR(e.mu_trough, 0.5, 1e-12);  // 2 - 10 x 0.15
    EXPECT_DOUBLE_EQ(e.t_trough, 110.0);
    EXPECT_NEAR(e.drop(), 1.5, 1e-12);
    EXPECT_NEAR(e.slip, 1.0 + 1e-5, 1e-12);  // 10 x 0.1 and the end step's creep
    EXPECT_NEAR(e.heat, 0.3, 1e-12);
    EXPECT_NEAR(e.heat_theoretical, 1.1, 1e-12);  // 11 steps of 0.1
    EXPECT_NEAR(e.kinetic_max, 0.51, 1e-12);
    EXPECT_NEAR(e.radiated, 0.5, 1e-12);
    EXPECT_DOUBLE_EQ(e.vmax, 5.0);
}

TEST(Events, RingingAfterASlipOrInAStickIsNoEvent) {
    Stream s;
    s.stick(100);
    s.slip();
    s.ringing(20);  // fast faces, |v|max above 2V: still the slip's own locking
    s.stick(100);
    s.ringing(2);  // a swing above the onset rate in a stick phase: no net slip, no heat
    s.stick(100);
    const auto ev = detect(s.rec);
    ASSERT_EQ(ev.size(), 1u);
    EXPECT_DOUBLE_EQ(ev[0].t_end, 131.0);  // the end waits for the quiet after the ringing
    EXPECT_NEAR(ev[0].mu_trough, 0.5, 1e-12);

    // Bursts of ringing with quiet gaps: each starts an event that the rule then rejects, for
    // its net slip (swings that cancel) or, where a swing is left over, for its zero heat.
    for (int swings : {4, 3}) {
        Stream r;
        r.stick(100);
        for (int k = 0; k < 5; ++k) {
            r.ringing(swings);
            r.stick(2);
        }
        EXPECT_TRUE(detect(r.rec).empty()) << swings << " swings";
    }
}

TEST(Events, SlipWithoutHeatIsNoEventOnAFaultWithFriction) {
    Stream s;
    s.stick(100);
    for (int k = 0; k < 10; ++k) s.step(0.1, -0.15, 0.0, 0.1, 5.0);  // slips, no heat
    s.stick(50);
    EXPECT_TRUE(detect(s.rec).empty());
    EventDetector d;  // a frictionless fault: the slip counts
    EventRule frictionless = rule();
    frictionless.heat_required = false;
    for (const StepRecord& r : s.rec) d.observe(frictionless, r);
    EXPECT_EQ(d.events().size(), 1u);
}

TEST(Events, UnloadedRecordsMakeNoEvent) {
    Stream s;
    s.stick(10);
    s.slip();
    for (StepRecord& r : s.rec) r.loaded = 0;
    EXPECT_TRUE(detect(s.rec).empty());
}

TEST(Events, SlipStraddlingACheckpointIsCataloguedAlike) {
    Stream s;
    s.stick(100);
    s.slip();
    s.stick(100);
    s.slip();
    s.stick(20);
    const std::size_t cut = 105;  // in the first slip
    RunProgress a;
    for (std::size_t k = 0; k < cut; ++k) a.events.observe(rule(), s.rec[k]);
    ASSERT_EQ(a.events.tracker().in_event, 1);

    Params p;
    p.geometry.nx = 8;
    p.geometry.block_rows = 4;
    Simulation sim(build_two_blocks(p));
    const fs::path f =
        fs::temp_directory_path() / ("lsm_events_test_" + std::to_string(::getpid()) + ".h5");
    write_checkpoint(f.string(), sim.state(), sim.observables(), a, "", nlohmann::json::object(),
                     "");
    CheckpointData c = read_checkpoint(f.string());
    fs::remove(f);
    fs::remove(f.string() + ".sha256");
    RunProgress& b = c.progress;
    EXPECT_EQ(std::memcmp(&a.events.tracker(), &b.events.tracker(), sizeof(EventTracker)), 0);
    for (std::size_t k = cut; k < s.rec.size(); ++k) {
        a.events.observe(rule(), s.rec[k]);
        b.events.observe(rule(), s.rec[k]);
    }
    const auto whole = detect(s.rec);
    ASSERT_EQ(whole.size(), 2u);
    ASSERT_EQ(b.events.events().size(), 2u);
    EXPECT_EQ(std::memcmp(whole.data(), b.events.events().data(), 2 * sizeof(SlipEvent)), 0);

    // A finished event survives the checkpoint too.
    write_checkpoint(f.string(), sim.state(), sim.observables(), b, "", nlohmann::json::object(),
                     "");
    CheckpointData c2 = read_checkpoint(f.string());
    fs::remove(f);
    fs::remove(f.string() + ".sha256");
    ASSERT_EQ(c2.progress.events.events().size(), 2u);
    EXPECT_EQ(std::memcmp(whole.data(), c2.progress.events.events().data(), 2 * sizeof(SlipEvent)),
              0);
}

// A fault that never locks (the gouge sheared with bonds at 1.04, docs/VALIDATION.md E4): between
// its slips it slides on at 0.6 and 0.9 times the loading rate in turn with |v|max three times
// the quiet speed, so the lock rule (rate < V and |v|max <= 2V) never holds. The settle rule
// ends each slip once the fault has fallen behind its loading by 2V tau: here tau = 20 steps,
// and the fault falls behind by 0.5 x 2V every second step, so 80 steps after the slip's end.
TEST(Events, AFaultThatNeverLocksEndsEachSlipWhenItFallsBehindItsLoading) {
    EventRule r = rule();
    r.settle_excess = r.onset_rate * 20.0;
    Stream s;
    auto slide = [&](int n) {  // mu_f rises by the part of the loading not taken up by slip
        for (int k = 0; k < n; ++k) {
            const double rate = (k % 2 ? 0.9 : 0.6) * r.onset_rate;
            s.step(rate, 0.01 * (1.0 - rate / r.onset_rate), 1e-4, 0.01, 0.03);
        }
    };
    slide(100);
    std::vector<double> slip_end;
    for (int c = 0; c < 3; ++c) {
        s.slip();
        slip_end.push_back(s.cur.t);
        slide(300);
    }
    EventDetector d, without;
    for (const StepRecord& x : s.rec) {
        d.observe(r, x);
        without.observe(rule(), x);  // the settle rule off (infinite): one event, never ended
    }
    ASSERT_EQ(d.events().size(), 3u);
    for (std::size_t c = 0; c < 3; ++c) {
        const SlipEvent& e = d.events()[c];
        EXPECT_DOUBLE_EQ(e.t_start, slip_end[c] - 10.0);
        // 80 steps after the slip's end, to the step (the fall comes in pairs of steps)
        EXPECT_GE(e.t_end, slip_end[c] + 79.0);
        EXPECT_LE(e.t_end, slip_end[c] + 81.0);
        EXPECT_NEAR(e.drop(), 1.5, 0.01);  // the slip's fall of mu_f (Stream::slip)
    }
    EXPECT_EQ(d.tracker().in_event, 0);
    EXPECT_TRUE(without.events().empty());
    EXPECT_EQ(without.tracker().in_event, 1);
}
