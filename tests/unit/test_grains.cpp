// Grains as rigid bodies (runner/grains.hpp) in scenes whose answer is known exactly: a rigid
// grain moved and spun reports its centre, angle and angular velocity; two grains rolling on each
// other without slip give a rolling share of 1, a pair sliding without rotation 0; the unwrapped
// (cumulative) rotation survives a checkpoint bit for bit.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <numbers>
#include <vector>

#include "checkpoint.hpp"
#include "files.hpp"
#include "grains.hpp"

using namespace lsm;
using namespace lsm::io;
namespace fs = std::filesystem;

namespace {

constexpr double kPi = std::numbers::pi;

// A hexagonal grain of 7 particles (a site and its 6 lattice neighbours, spacing r0 = 1).
std::vector<double> hex_x() {
    std::vector<double> x = {0.0};
    for (int k = 0; k < 6; ++k) x.push_back(std::cos(kPi / 3.0 * k));
    return x;
}
std::vector<double> hex_z() {
    std::vector<double> z = {0.0};
    for (int k = 0; k < 6; ++k) z.push_back(std::sin(kPi / 3.0 * k));
    return z;
}

// A model of grains only (what GrainBodies reads: n, grain, grains, periodicity, mass).
Model grains_model(const std::vector<std::int32_t>& grain, double length_x) {
    Model m;
    m.n = static_cast<int>(grain.size());
    m.grain = grain;
    std::int32_t ng = 0;
    for (std::int32_t g : grain) ng = std::max(ng, g + 1);
    m.grains.assign(static_cast<std::size_t>(ng), Grain{GrainShape::hexagon});
    m.periodic_x = length_x > 0.0;
    m.length_x = length_x;
    return m;
}

State state_of(const std::vector<double>& x, const std::vector<double>& z) {
    State s;
    s.x = x;
    s.z = z;
    s.vx.assign(x.size(), 0.0);
    s.vz.assign(x.size(), 0.0);
    return s;
}

double wrap(double x, double L) {
    return x - L * std::floor(x / L);
}

// The hexagon rotated by theta about its centre, moved to (cx, cz), x wrapped into [0, L), and
// moving rigidly at (vx, vz) + omega x r.
State rigid_hexagon(double theta, double cx, double cz, double vx, double vz, double omega,
                    double L) {
    const auto X = hex_x(), Z = hex_z();
    State s = state_of(X, Z);
    for (std::size_t p = 0; p < X.size(); ++p) {
        const double rx = std::cos(theta) * X[p] - std::sin(theta) * Z[p];
        const double rz = std::sin(theta) * X[p] + std::cos(theta) * Z[p];
        s.x[p] = wrap(cx + rx, L);
        s.z[p] = cz + rz;
        s.vx[p] = vx - omega * rz;
        s.vz[p] = vz + omega * rx;
    }
    return s;
}

}  // namespace

TEST(Grains, RigidGrainMovedAndSpunReportsItsCentreAngleAndAngularVelocity) {
    const double L = 10.0;  // periodic: the grain is placed across the seam x = 0 = L
    const Model m = grains_model({0, 0, 0, 0, 0, 0, 0}, L);
    const GrainBodies bodies(m, rigid_hexagon(0.0, 5.0, 2.0, 0.0, 0.0, 0.0, L));
    ASSERT_EQ(bodies.size(), 1u);
    EXPECT_EQ(bodies.rigid_count(), 1);
    for (double theta : {0.3, -1.2, 3.0}) {
        const double omega = 0.0137, vx = 0.02, vz = -0.005;
        std::vector<GrainKinematics> k;
        bodies.kinematics(rigid_hexagon(theta, 0.2, -3.0, vx, vz, omega, L), k);
        // Tolerances: rounding of sums of 7 terms of size r0 (or r0 |v|), a few ulp each:
        // 1e-13 is ~500 ulp of 1.
        EXPECT_NEAR(k[0].x, 0.2, 1e-13) << theta;
        EXPECT_NEAR(k[0].z, -3.0, 1e-13) << theta;
        EXPECT_NEAR(k[0].vx, vx, 1e-15) << theta;
        EXPECT_NEAR(k[0].vz, vz, 1e-15) << theta;
        EXPECT_NEAR(k[0].angle, theta, 1e-13) << theta;
        EXPECT_NEAR(k[0].omega, omega, 1e-13 * omega) << theta;
    }
}

// A triangle whose third particle passed through the edge of the other two (its linear bonds
// allow it; seen at mu 1.7, docs/VALIDATION.md, E5): its particles are the mirror image of the
// built shape, which no rotation reproduces. Flagged at every orientation of the mirror image,
// never for a turned triangle; its snapshot rotation is NaN (meaningless), its omega kept.
TEST(Grains, TriangleInsideOutIsFlaggedInvertedAndHasNoRotation) {
    const double h = std::sqrt(3.0) / 2.0;
    const std::vector<double> X = {0.0, 1.0, 0.5}, Z = {0.0, 0.0, h};
    const Model m = grains_model({0, 0, 0}, 0.0);
    const GrainBodies bodies(m, state_of(X, Z));
    ASSERT_EQ(bodies.rigid_count(), 1);
    for (double theta = -3.1; theta < 3.2; theta += 0.2) {
        const double c = std::cos(theta), sn = std::sin(theta);
        State turned = state_of(X, Z), mirrored = state_of(X, Z);
        for (std::size_t p = 0; p < 3; ++p) {
            turned.x[p] = c * X[p] - sn * Z[p];
            turned.z[p] = sn * X[p] + c * Z[p];
            mirrored.x[p] = c * X[p] + sn * Z[p];  // the turn of the shape reflected in z
            mirrored.z[p] = sn * X[p] - c * Z[p];
        }
        std::vector<GrainKinematics> k;
        bodies.kinematics(turned, k);
        EXPECT_FALSE(k[0].inverted) << theta;
        EXPECT_NEAR(k[0].angle, theta, 1e-13) << theta;
        bodies.kinematics(mirrored, k);
        EXPECT_TRUE(k[0].inverted) << theta;
        GrainProgress progress;
        progress.turns = {0};
        std::vector<double> rot, om;
        bodies.particle_fields(mirrored, progress, rot, om);
        EXPECT_TRUE(std::isnan(rot[0])) << theta;
        EXPECT_EQ(om[0], 0.0) << theta;  // at rest: omega is still defined
    }
}

// The same triangle observed turned to -3.0 rad, then inside out, then turned to -3.0 rad
// again. The inside-out fit's angle is meaningless, so neither the step into the mirror image
// nor the step back out of it may count a whole turn: the grain ends where it started, with no
// turn. (Without the step back out, the jump from the mirror image's angle to -3.0 rad, below
// -pi for most orientations, was counted as a turn: 2 pi of rotation that never happened.)
TEST(Grains, TriangleTurningBackFromInsideOutCountsNoTurn) {
    const double h = std::sqrt(3.0) / 2.0, theta0 = -3.0;
    const std::vector<double> X = {0.0, 1.0, 0.5}, Z = {0.0, 0.0, h};
    const Model m = grains_model({0, 0, 0}, 0.0);
    const State ref = state_of(X, Z);
    const auto placed = [&](double theta, double mirror) {  // mirror -1: reflected in z first
        State s = state_of(X, Z);
        const double c = std::cos(theta), sn = std::sin(theta);
        for (std::size_t p = 0; p < 3; ++p) {
            s.x[p] = c * X[p] - sn * mirror * Z[p];
            s.z[p] = sn * X[p] + c * mirror * Z[p];
        }
        return s;
    };
    const std::vector<Contact> none;
    int jumps_past_pi = 0;  // orientations whose way back would cross the wrap without the fix
    for (double phi = -3.1; phi < 3.2; phi += 0.2) {
        GrainRecorder recorder(m, ref);
        GrainProgress progress;
        State s0 = placed(theta0, 1.0);
        recorder.start(s0, progress);
        const State inside_out = placed(phi, -1.0);
        std::vector<GrainKinematics> k;
        recorder.bodies().kinematics(inside_out, k);
        ASSERT_TRUE(k[0].inverted) << phi;
        if (theta0 - k[0].angle < -std::numbers::pi) ++jumps_past_pi;
        recorder.observe(m, inside_out, none, 1.0, progress);
        recorder.observe(m, placed(theta0, 1.0), none, 1.0, progress);
        EXPECT_EQ(progress.turns[0], 0) << phi;
        recorder.bodies().kinematics(placed(theta0, 1.0), k);
        // the angle's rounding, as in TriangleInsideOutIsFlaggedInvertedAndHasNoRotation
        EXPECT_NEAR(GrainBodies::rotation(k[0], progress.turns[0]), theta0, 1e-13) << phi;
    }
    EXPECT_GT(jumps_past_pi, 0);  // the case the test is about did occur
}

TEST(Grains, OneParticleGrainHasNoRotation) {
    const Model m = grains_model({0}, 0.0);
    const GrainBodies bodies(m, state_of({1.0}, {2.0}));
    EXPECT_EQ(bodies.rigid_count(), 0);
    std::vector<GrainKinematics> k;
    State s = state_of({1.5}, {2.0});
    s.vx[0] = 0.3;
    bodies.kinematics(s, k);
    EXPECT_EQ(k[0].angle, 0.0);
    EXPECT_EQ(k[0].omega, 0.0);
    EXPECT_EQ(k[0].vx, 0.3);
    GrainProgress progress;
    progress.turns = {0};
    std::vector<double> rot, om;
    bodies.particle_fields(s, progress, rot, om);
    EXPECT_TRUE(std::isnan(rot[0]));  // undefined: particles have no rotational freedom
}

namespace {

// Two triangles touching tip to tip: grain A (particles 0-2) points down onto grain B (3-5),
// which points up; the contact is A's tip (0) on B's tip (3), gap 0.95 r0 along z. A's centre is
// straight above its tip, B's straight below its own.
struct TwoTriangles {
    Model m = grains_model({0, 0, 0, 1, 1, 1}, 0.0);
    State s;
    std::vector<Contact> contacts;
    TwoTriangles() {
        const double h = std::sqrt(3.0) / 2.0, gap = 0.95;
        s = state_of({0.0, -0.5, 0.5, 0.0, -0.5, 0.5}, {0.0, h, h, -gap, -gap - h, -gap - h});
        Contact c;
        c.i = 0;
        c.j = 3;
        c.r = gap;
        c.ex = 0.0;  // e_r from j to i
        c.ez = 1.0;
        c.tx = -c.ez;  // t = perp(e_r) (workspace.hpp)
        c.tz = c.ex;
        c.a_dyn = 0.42 * (1.0 - gap);  // Eq. 10 with mu 0.42, k = M = r0 = 1
        contacts.push_back(c);
    }
    // Grain A (particles 0-2) moves rigidly: centre velocity (vx, vz), angular velocity omega.
    void move_a(double vx, double vz, double omega) {
        const double cx = 0.0, cz = std::sqrt(3.0) / 3.0;  // A's centre
        for (std::size_t p = 0; p < 3; ++p) {
            s.vx[p] = vx - omega * (s.z[p] - cz);
            s.vz[p] = vz + omega * (s.x[p] - cx);
        }
    }
};

}  // namespace

TEST(Grains, TwoGrainsRollingWithoutSlipHaveRollingShareOne) {
    TwoTriangles t;
    const GrainBodies bodies(t.m, t.s);
    // A rolls on B (at rest): its centre moves at -omega x d, d = (0, -cz) from its centre to its
    // tip, so that the tip (the contact) stands still.
    const double omega = 0.01, cz = std::sqrt(3.0) / 3.0;
    t.move_a(-omega * cz, 0.0, omega);
    std::vector<GrainKinematics> k;
    bodies.kinematics(t.s, k);
    const ContactMotion c = bodies.contact_motion(t.m, t.s, t.contacts, k, 1.0);
    // The centres' relative motion along t = (-1, 0) is omega cz per unit time, all of it rolling.
    EXPECT_NEAR(c.centre, omega * cz, 1e-16);
    // Slip: rounding of the tip's velocity V + omega x d ~ 1e-18, against |u| ~ 6e-3.
    EXPECT_NEAR(rolling_share(c), 1.0, 1e-12);
    EXPECT_NEAR(rolling_share_unweighted(c), 1.0, 1e-12);
    EXPECT_NEAR(rolling_heat(c), 0.42 * 0.05 * omega * cz, 1e-15);  // all the heat kept
    // Rigid grains: the rotation explains all of the non-slipping motion, nothing is deformation
    // (rounding of omega's least-squares sums, ~1e-16 of |u|).
    EXPECT_NEAR(c.rotation_heat, c.centre_heat, 1e-15);
    EXPECT_NEAR(c.deformation_heat, 0.0, 1e-15);
}

TEST(Grains, PairSlidingWithoutRotationHasRollingShareZero) {
    TwoTriangles t;
    const GrainBodies bodies(t.m, t.s);
    t.move_a(0.01, 0.0, 0.0);  // A slides over B along the contact's tangent, no rotation
    std::vector<GrainKinematics> k;
    bodies.kinematics(t.s, k);
    const ContactMotion c = bodies.contact_motion(t.m, t.s, t.contacts, k, 1.0);
    EXPECT_NEAR(c.slip, 0.01, 1e-17);
    // The centre's velocity is the mean of three equal velocities: equal to rounding (1 ulp).
    EXPECT_NEAR(rolling_share(c), 0.0, 1e-15);
    EXPECT_NEAR(rolling_share_unweighted(c), 0.0, 1e-15);
    // Heat of the slip at dynamic friction: M a_d |w| dt.
    EXPECT_NEAR(c.slip_heat, 0.42 * 0.05 * 0.01, 1e-17);
    EXPECT_NEAR(c.rotation_heat, 0.0, 1e-17);  // omega = 0 to rounding
    EXPECT_NEAR(c.deformation_heat, 0.0, 1e-17);
}

TEST(Grains, ContactsInsideAGrainOrBetweenBlockParticlesAreNotCounted) {
    TwoTriangles t;
    t.m.grain = {0, 0, 0, -1, -1, -1};  // B is part of a block now
    t.m.grains.resize(1);
    const GrainBodies bodies(t.m, t.s);
    t.move_a(0.01, 0.0, 0.0);
    std::vector<GrainKinematics> k;
    bodies.kinematics(t.s, k);
    std::vector<Contact> inside = t.contacts;
    inside[0].j = 1;  // A's own particle (an unbonded pair inside a grain that lost a bond)
    EXPECT_EQ(bodies.contact_motion(t.m, t.s, inside, k, 1.0).centre, 0.0);
    inside[0].i = 4;  // two block particles
    inside[0].j = 5;
    EXPECT_EQ(bodies.contact_motion(t.m, t.s, inside, k, 1.0).centre, 0.0);
    // Grain to block particle: counted, the block particle its own body.
    EXPECT_NEAR(bodies.contact_motion(t.m, t.s, t.contacts, k, 1.0).slip, 0.01, 1e-17);
}

// A grain spun 0.5 rad per step for 20 steps (10 rad: past +pi three times) with a checkpoint
// after step 10: a run resumed from it (fresh reference, angles recomputed from the State, whole
// turns from the file) reports the same cumulative rotation, bit for bit, as one that never
// stopped, and both report 10 rad.
TEST(Grains, CumulativeRotationIsUnwrappedAndSurvivesACheckpointBitExact) {
    const double L = 10.0, step = 0.5;
    const Model m = grains_model({0, 0, 0, 0, 0, 0, 0}, L);
    const State ref = rigid_hexagon(0.0, 5.0, 2.0, 0.0, 0.0, 0.0, L);
    auto at = [&](int n) {
        State s = rigid_hexagon(step * n, 0.1 * n, 2.0, 0.1, 0.0, step, L);
        s.step = n;
        return s;
    };
    const std::vector<Contact> none;
    auto cumulative = [&](const GrainRecorder& r, const State& s, const GrainProgress& p) {
        std::vector<GrainKinematics> k;
        r.bodies().kinematics(s, k);
        return GrainBodies::rotation(k[0], p.turns[0]);
    };

    GrainRecorder a(m, ref);
    GrainProgress pa;
    a.start(ref, pa);
    for (int n = 1; n <= 20; ++n) a.observe(m, at(n), none, 1.0, pa);

    GrainRecorder b(m, ref);
    RunProgress pb;
    b.start(ref, pb.grains);
    for (int n = 1; n <= 10; ++n) b.observe(m, at(n), none, 1.0, pb.grains);
    ASSERT_EQ(pb.grains.turns[0], 1);  // 5 rad: the angle wrapped once
    const fs::path f =
        fs::temp_directory_path() / ("lsm_grains_test_" + std::to_string(::getpid()) + ".h5");
    write_checkpoint(f.string(), at(10), Observables{}, pb, "name: g\n",
                     nlohmann::json{{"name", "g"}}, "abc");
    CheckpointData c = read_checkpoint(f.string());
    fs::remove(f);
    fs::remove(checksum_path(f.string()));
    EXPECT_EQ(c.progress.grains.turns, pb.grains.turns);
    GrainRecorder resumed(m, ref);
    resumed.start(c.state, c.progress.grains);
    for (int n = 11; n <= 20; ++n) resumed.observe(m, at(n), none, 1.0, c.progress.grains);

    const double rot_a = cumulative(a, at(20), pa),
                 rot_b = cumulative(resumed, at(20), c.progress.grains);
    EXPECT_EQ(rot_a, rot_b);  // bit for bit
    EXPECT_EQ(pa.turns[0], 2);
    // 20 x 0.5 rad; tolerance: the angle's rounding (see above), 1e-13.
    EXPECT_NEAR(rot_a, 10.0, 1e-13);
}
