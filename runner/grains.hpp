// Grains as rigid bodies (docs/MODEL.md, "Grains as bodies"). The gouge's grains (Model::grains;
// a particle's grain is Model::grain) are followed from their particles by least squares: centre
// of mass, rotation angle against the shape the grain was built with, angular velocity. The
// relative motion at every frictional contact that involves a grain is split into slip at the
// contact (what the friction acts on, what makes heat) and rolling (the part of the two bodies'
// relative motion that the contact does not slip).
//
// A one-particle grain (GrainShape::single) has a centre and a velocity but no rotation: the
// particles of this model have no rotational degree of freedom. It is a body of the contact
// split (one that can only slide) and is left out of the rotation figures. Block particles
// (grain -1) are bodies of their own for the split: a block is elastic, and the face particle
// that touches a grain moves with the face.
//
// The analysis lives in the runner and changes nothing in the step. Its memory (whole turns of
// each grain's angle, the running sums of the contact split) is in RunProgress (checkpoint.hpp),
// the rest is recomputed from the Model, the State and the reference shape (the State the
// lattice is built with, rebuilt bit for bit from the same Params), so that a resumed run
// reports what an uninterrupted one does.
#pragma once

#include <cstdint>
#include <vector>

#include "lsm/stepper.hpp"

namespace lsm::io {

// Running sums over steps and over the contacts between two bodies at least one of which is a
// grain (checkpointed as bytes). Per contact (workspace.hpp's Contact, tangent t):
//   w = (v_i - v_j) . t, the slip rate at the contact (the friction acts on it, Eq. 11; the heat
//       is booked from it, Eqs. 75-77);
//   u = (V_I - V_J) . t, the same for the velocities of the two bodies' centres (a grain's
//       centre of mass; a block particle's own velocity);
//   M a_d, the contact's dynamic friction force (Eq. 10).
//   rho = (omega_J x (x_j - X_J) - omega_I x (x_i - X_I)) . t, the part of u - w the two bodies'
//       rigid rotations explain (least-squares omega; 0 for a single or a block particle).
// u - w is the bodies' relative motion that the contact does not slip (rolling, in the wide
// sense); for rigid grains it is rho exactly, and u - w - rho is the grains' deformation.
// Sums use the velocities v(t + dt) at the end of each step times its dt.
struct ContactMotion {
    double slip = 0.0;              // sum |w| dt, r0
    double centre = 0.0;            // sum |u| dt, r0
    double slip_heat = 0.0;         // sum M a_d |w| dt, energy: the slip's heat at dynamic friction
    double centre_heat = 0.0;       // sum M a_d |u| dt, energy: the heat had every contact slid the
                                    //   whole relative motion of its two bodies (no rolling)
    double rotation_heat = 0.0;     // sum M a_d |rho| dt: the same for the rigid-rotation part
    double deformation_heat = 0.0;  // sum M a_d |u - w - rho| dt: and for the deformation part
};
static_assert(sizeof(ContactMotion) == 6 * 8, "ContactMotion is checkpointed as bytes");

ContactMotion operator-(const ContactMotion& a, const ContactMotion& b);
ContactMotion operator+(const ContactMotion& a, const ContactMotion& b);
// The share of the bodies' relative motion taken up by rolling, weighted by the contacts'
// friction: 1 - slip_heat / centre_heat (1: rolling without slip, 0: sliding without rolling;
// below 0 where the contacts slip more than the centres move, e.g. a grain spinning in place).
// NaN without relative motion.
double rolling_share(const ContactMotion& m);
// The same by distance alone, 1 - slip / centre.
double rolling_share_unweighted(const ContactMotion& m);
// The heat rolling kept from being made: centre_heat - slip_heat (energy).
inline double rolling_heat(const ContactMotion& m) {
    return m.centre_heat - m.slip_heat;
}

// What a run keeps of the grains (RunProgress, checkpointed).
struct GrainProgress {
    std::vector<std::int32_t> turns;  // per grain: whole turns of its unwrapped angle
    ContactMotion motion;             // the contact split from the start of the run
};

// One grain at one State.
struct GrainKinematics {
    double x = 0.0, z = 0.0;    // centre of mass, x wrapped into [0, length_x)
    double vx = 0.0, vz = 0.0;  // centre-of-mass velocity
    double angle = 0.0;         // rotation from the reference shape, least squares, (-pi, pi], rad,
                                //   counter-clockwise in the (x, z) plane; 0 for a single
    double omega = 0.0;  // angular velocity sum r x v / sum |r|^2 about the centre, rad per time
    // The particles are in mirror order against the built shape (three or more particles, one
    // passed through the others: the bonds are linear springs). No rotation maps the shape onto
    // them, so `angle` has no meaning (the least-squares fit is ill-conditioned); omega, fitted
    // without the shape, still has.
    bool inverted = false;
};

// The grains of a Model as bodies: their particles and reference shapes.
class GrainBodies {
  public:
    // `reference`: positions the grains' shapes are taken from (the State the lattice is built
    // with, in which every grain is its ideal shape shifted rigidly).
    GrainBodies(const Model& m, const State& reference);
    std::size_t size() const { return inertia_.size(); }  // all grains, singles included
    bool rigid(std::size_t g) const { return begin_[g + 1] - begin_[g] >= 2; }
    std::int64_t rigid_count() const { return rigid_count_; }
    // Every grain's kinematics at `s` (out resized to size()).
    void kinematics(const State& s, std::vector<GrainKinematics>& out) const;
    // Cumulative rotation of grain g: its angle plus its whole turns, rad.
    static double rotation(const GrainKinematics& k, std::int32_t turns);
    // The contact split over one step of length dt (ContactMotion's definitions) for the
    // contacts at `s` and the grains' kinematics `k` at `s`.
    ContactMotion contact_motion(const Model& m, const State& s,
                                 const std::vector<Contact>& contacts,
                                 const std::vector<GrainKinematics>& k, double dt) const;
    // Per particle: its grain's cumulative rotation and angular velocity (NaN outside grains
    // of two particles or more).
    void particle_fields(const State& s, const GrainProgress& progress,
                         std::vector<double>& rotation, std::vector<double>& omega) const;

  private:
    double spin_along(const State& s, std::size_t p, std::int32_t g,
                      const std::vector<GrainKinematics>& k, double tx, double tz) const;
    double length_x_ = 0.0;
    std::vector<std::int32_t> begin_;    // grain g's particles: member_[begin_[g] .. begin_[g+1])
    std::vector<std::int32_t> member_;   // in particle order
    std::vector<double> ref_x_, ref_z_;  // per member: reference position about the centre
    std::vector<double> inertia_;        // per grain: sum |ref|^2 (r0^2)
    mutable std::vector<double> rel_x_, rel_z_;  // kinematics scratch: member - first member
    std::int64_t rigid_count_ = 0;
};

// The run's per-step bookkeeping (one writer after each step, like EventRecorder): unwraps each
// grain's angle into whole turns (the angle changes by at most 2 |v|max dt / r0 in a step, every
// particle being >= r0/2 from its grain's centre: far below pi) and adds the step's contact split
// to the progress.
class GrainRecorder {
  public:
    GrainRecorder(const Model& m, const State& reference) : bodies_(m, reference) {}
    // The angles of the State the run continues from (fresh or resumed); sizes a fresh
    // progress. Throws OutputError when a resumed progress does not fit the model.
    void start(const State& s, GrainProgress& progress);
    void after_step(const Simulation& sim, GrainProgress& progress);
    // The same for a State, its contacts and the step dt that led to it.
    void observe(const Model& m, const State& s, const std::vector<Contact>& contacts, double dt,
                 GrainProgress& progress);
    const GrainBodies& bodies() const { return bodies_; }
    double seconds() const { return seconds_; }  // wall time spent here (reporting only)

  private:
    GrainBodies bodies_;
    std::vector<GrainKinematics> now_;   // observe(): this State's (scratch)
    std::vector<GrainKinematics> prev_;  // the last State's: its angles and inverted flags
    double seconds_ = 0.0;
};

}  // namespace lsm::io
