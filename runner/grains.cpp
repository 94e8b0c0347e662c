#include "grains.hpp"

#include <chrono>
#include <cmath>
#include <limits>
#include <numbers>
#include <utility>

#include "files.hpp"

namespace lsm::io {

ContactMotion operator-(const ContactMotion& a, const ContactMotion& b) {
    return {a.slip - b.slip,
            a.centre - b.centre,
            a.slip_heat - b.slip_heat,
            a.centre_heat - b.centre_heat,
            a.rotation_heat - b.rotation_heat,
            a.deformation_heat - b.deformation_heat};
}

ContactMotion operator+(const ContactMotion& a, const ContactMotion& b) {
    return {a.slip + b.slip,
            a.centre + b.centre,
            a.slip_heat + b.slip_heat,
            a.centre_heat + b.centre_heat,
            a.rotation_heat + b.rotation_heat,
            a.deformation_heat + b.deformation_heat};
}

double rolling_share(const ContactMotion& m) {
    return m.centre_heat > 0.0 ? 1.0 - m.slip_heat / m.centre_heat
                               : std::numeric_limits<double>::quiet_NaN();
}

double rolling_share_unweighted(const ContactMotion& m) {
    return m.centre > 0.0 ? 1.0 - m.slip / m.centre : std::numeric_limits<double>::quiet_NaN();
}

namespace {

// Minimum image of an x difference on a periodic lattice of length L (L = 0: not periodic), for
// the particles of one grain: x is wrapped into [0, L) and a grain spans a few r0, so |dx| < L
// and one shift by L suffices (no division in the per-step loop).
double min_image(double dx, double L) {
    if (L > 0.0) {
        if (dx > 0.5 * L) return dx - L;
        if (dx < -0.5 * L) return dx + L;
    }
    return dx;
}

}  // namespace

GrainBodies::GrainBodies(const Model& m, const State& ref)
    : length_x_(m.periodic_x ? m.length_x : 0.0) {
    const std::size_t ng = m.grains.size();
    begin_.assign(ng + 1, 0);
    for (std::int32_t g : m.grain)
        if (g >= 0) ++begin_[static_cast<std::size_t>(g) + 1];
    for (std::size_t g = 0; g < ng; ++g) begin_[g + 1] += begin_[g];
    member_.resize(static_cast<std::size_t>(begin_[ng]));
    std::vector<std::int32_t> fill(begin_.begin(), begin_.end() - 1);
    for (std::int32_t p = 0; p < m.n; ++p) {
        const std::int32_t g = m.grain[static_cast<std::size_t>(p)];
        if (g >= 0) member_[static_cast<std::size_t>(fill[static_cast<std::size_t>(g)]++)] = p;
    }
    // The reference shape: positions about the centre (minimum image from the first particle).
    ref_x_.assign(member_.size(), 0.0);
    ref_z_.assign(member_.size(), 0.0);
    inertia_.assign(ng, 0.0);
    for (std::size_t g = 0; g < ng; ++g) {
        const auto b = static_cast<std::size_t>(begin_[g]),
                   e = static_cast<std::size_t>(begin_[g + 1]);
        const auto p0 = static_cast<std::size_t>(member_[b]);
        double mx = 0.0, mz = 0.0;
        for (std::size_t k = b; k < e; ++k) {
            const auto p = static_cast<std::size_t>(member_[k]);
            ref_x_[k] = min_image(ref.x[p] - ref.x[p0], length_x_);
            ref_z_[k] = ref.z[p] - ref.z[p0];
            mx += ref_x_[k];
            mz += ref_z_[k];
        }
        const double inv = 1.0 / static_cast<double>(e - b);
        mx *= inv;
        mz *= inv;
        for (std::size_t k = b; k < e; ++k) {
            ref_x_[k] -= mx;
            ref_z_[k] -= mz;
            inertia_[g] += ref_x_[k] * ref_x_[k] + ref_z_[k] * ref_z_[k];
        }
        if (rigid(g)) ++rigid_count_;
    }
}

// All particles have the mass M: the centre is the mean position, the centre velocity the mean
// velocity. Angle (2-D least squares, the rotation R(theta) minimising sum |r - R r_ref|^2):
// tan theta = sum (r_ref x r) / sum (r_ref . r). Angular velocity: the omega minimising
// sum |v - V - omega x r|^2, omega = sum r x (v - V) / sum |r|^2.
void GrainBodies::kinematics(const State& s, std::vector<GrainKinematics>& out) const {
    out.resize(size());
    rel_x_.resize(member_.size());
    rel_z_.resize(member_.size());
    for (std::size_t g = 0; g < size(); ++g) {
        const auto b = static_cast<std::size_t>(begin_[g]),
                   e = static_cast<std::size_t>(begin_[g + 1]);
        const auto p0 = static_cast<std::size_t>(member_[b]);
        const double inv = 1.0 / static_cast<double>(e - b);
        double mx = 0.0, mz = 0.0, vx = 0.0, vz = 0.0;
        for (std::size_t k = b; k < e; ++k) {
            const auto p = static_cast<std::size_t>(member_[k]);
            rel_x_[k] = min_image(s.x[p] - s.x[p0], length_x_);
            rel_z_[k] = s.z[p] - s.z[p0];
            mx += rel_x_[k];
            mz += rel_z_[k];
            vx += s.vx[p];
            vz += s.vz[p];
        }
        mx *= inv;
        mz *= inv;
        GrainKinematics& K = out[g];
        K.vx = vx * inv;
        K.vz = vz * inv;
        K.x = s.x[p0] + mx;
        if (length_x_ > 0.0) K.x -= length_x_ * std::floor(K.x / length_x_);
        K.z = s.z[p0] + mz;
        if (!rigid(g)) {
            K.angle = K.omega = 0.0;
            continue;
        }
        double cross = 0.0, dot = 0.0, ang = 0.0, rr = 0.0;
        // H = sum r r_ref' (its trace is `dot`, its antisymmetric part `cross`): det H < 0 where
        // the best orthogonal map from the shape onto the particles is a reflection.
        double hxx = 0.0, hxz = 0.0, hzx = 0.0, hzz = 0.0;
        for (std::size_t k = b; k < e; ++k) {
            const auto p = static_cast<std::size_t>(member_[k]);
            const double rx = rel_x_[k] - mx, rz = rel_z_[k] - mz;
            cross += ref_x_[k] * rz - ref_z_[k] * rx;
            dot += ref_x_[k] * rx + ref_z_[k] * rz;
            ang += rx * (s.vz[p] - K.vz) - rz * (s.vx[p] - K.vx);
            rr += rx * rx + rz * rz;
            hxx += rx * ref_x_[k];
            hxz += rx * ref_z_[k];
            hzx += rz * ref_x_[k];
            hzz += rz * ref_z_[k];
        }
        K.angle = std::atan2(cross, dot);
        K.omega = rr > 0.0 ? ang / rr : 0.0;
        // (two particles are a line: det H is 0 but for rounding)
        K.inverted = e - b >= 3 && hxx * hzz - hxz * hzx < 0.0;
    }
}

double GrainBodies::rotation(const GrainKinematics& k, std::int32_t turns) {
    return k.angle + 2.0 * std::numbers::pi * static_cast<double>(turns);
}

// omega x (x_p - X) . t for particle p of body g (a grain of two particles or more; else 0).
double GrainBodies::spin_along(const State& s, std::size_t p, std::int32_t g,
                               const std::vector<GrainKinematics>& k, double tx, double tz) const {
    if (g < 0) return 0.0;
    const GrainKinematics& K = k[static_cast<std::size_t>(g)];
    const double rx = min_image(s.x[p] - K.x, length_x_), rz = s.z[p] - K.z;
    return K.omega * (rx * tz - rz * tx);
}

ContactMotion GrainBodies::contact_motion(const Model& m, const State& s,
                                          const std::vector<Contact>& contacts,
                                          const std::vector<GrainKinematics>& k, double dt) const {
    ContactMotion d;
    for (const Contact& c : contacts) {
        const auto i = static_cast<std::size_t>(c.i), j = static_cast<std::size_t>(c.j);
        const std::int32_t gi = m.grain[i], gj = m.grain[j];
        if ((gi < 0 && gj < 0) || gi == gj) continue;  // block to block, or inside one grain
        const double w = (s.vx[i] - s.vx[j]) * c.tx + (s.vz[i] - s.vz[j]) * c.tz;
        const double Vxi = gi >= 0 ? k[static_cast<std::size_t>(gi)].vx : s.vx[i];
        const double Vzi = gi >= 0 ? k[static_cast<std::size_t>(gi)].vz : s.vz[i];
        const double Vxj = gj >= 0 ? k[static_cast<std::size_t>(gj)].vx : s.vx[j];
        const double Vzj = gj >= 0 ? k[static_cast<std::size_t>(gj)].vz : s.vz[j];
        const double u = (Vxi - Vxj) * c.tx + (Vzi - Vzj) * c.tz;
        const double rho =
            spin_along(s, j, gj, k, c.tx, c.tz) - spin_along(s, i, gi, k, c.tx, c.tz);
        const double force = m.mass * c.a_dyn;
        d.slip += std::abs(w) * dt;
        d.centre += std::abs(u) * dt;
        d.slip_heat += force * std::abs(w) * dt;
        d.centre_heat += force * std::abs(u) * dt;
        d.rotation_heat += force * std::abs(rho) * dt;
        d.deformation_heat += force * std::abs(u - w - rho) * dt;
    }
    return d;
}

void GrainBodies::particle_fields(const State& s, const GrainProgress& progress,
                                  std::vector<double>& rotation, std::vector<double>& omega) const {
    std::vector<GrainKinematics> k;
    kinematics(s, k);
    const double nan = std::numeric_limits<double>::quiet_NaN();
    rotation.assign(s.x.size(), nan);
    omega.assign(s.x.size(), nan);
    for (std::size_t g = 0; g < size(); ++g) {
        if (!rigid(g)) continue;
        const double rot = k[g].inverted ? nan : GrainBodies::rotation(k[g], progress.turns[g]);
        for (auto q = begin_[g]; q < begin_[g + 1]; ++q) {
            const auto p = static_cast<std::size_t>(member_[static_cast<std::size_t>(q)]);
            rotation[p] = rot;
            omega[p] = k[g].omega;
        }
    }
}

void GrainRecorder::start(const State& s, GrainProgress& progress) {
    if (progress.turns.empty() && s.step == 0) progress.turns.assign(bodies_.size(), 0);
    if (progress.turns.size() != bodies_.size())
        throw OutputError("the checkpoint's grain record holds " +
                          std::to_string(progress.turns.size()) + " grains, the model " +
                          std::to_string(bodies_.size()));
    bodies_.kinematics(s, prev_);
}

void GrainRecorder::after_step(const Simulation& sim, GrainProgress& progress) {
    if (bodies_.size() == 0) return;
    const auto t0 = std::chrono::steady_clock::now();
    observe(sim.model(), sim.state(), sim.workspace().contacts, sim.observables().dt, progress);
    seconds_ += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

void GrainRecorder::observe(const Model& m, const State& s, const std::vector<Contact>& contacts,
                            double dt, GrainProgress& progress) {
    bodies_.kinematics(s, now_);
    constexpr double pi = std::numbers::pi;
    for (std::size_t g = 0; g < now_.size(); ++g) {
        const double d = now_[g].angle - prev_[g].angle;
        // An inverted grain's angle jumps from step to step: no turn is counted into the mirror
        // image, inside it, or on the way back out (from its meaningless last angle).
        if (!now_[g].inverted && !prev_[g].inverted) {
            if (d > pi) progress.turns[g] -= 1;   // crossed -pi turning clockwise
            if (d < -pi) progress.turns[g] += 1;  // crossed +pi turning counter-clockwise
        }
    }
    progress.motion = progress.motion + bodies_.contact_motion(m, s, contacts, now_, dt);
    std::swap(prev_, now_);
}

}  // namespace lsm::io
