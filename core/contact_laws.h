#pragma once
// Contact laws as small pure functions of an explicit contact geometry. One path serves
// particle-particle and particle-wall contacts: a wall is a partner with infinite mass and radius.
#include <cmath>
#include <type_traits>

#include "contact_params.h"
#include "vec.h"

namespace tw {

// Geometry and kinematics of one contact, as seen from particle i (the partner is j or a wall).
struct ContactGeometry {
  Vec3 normal;          // unit, from partner towards particle i
  double overlap;       // m, > 0 in contact
  // The contact point lies on the line of centres: at x_i - arm_i n and at x_partner + arm_partner n
  // (spheres and closest-point wall contacts alike), so torques need one cross product, n x f.
  double arm_i;         // m, from the centre of i to the contact point
  double arm_partner;   // m, from the partner's centre to the contact point (0 for walls)
  Vec3 rel_velocity;    // m/s, velocity of i's material minus partner's material at the contact point
  Vec3 rel_omega;       // rad/s, omega_i - omega_partner
  double eff_mass;      // kg, reduced mass (m_i for a wall)
  double eff_radius;    // m, reduced radius (r_i for a flat wall)
};

// Spring elongations carried from step to step. Zero when a contact is new.
struct ContactHistory {
  Vec3 sliding = Vec3::Zero();   // m
  Vec3 rolling = Vec3::Zero();   // m
  double torsion = 0.0;          // m
  // Wall contacts only: overlap the contact was born with, or gained in one step, beyond what the
  // sphere's motion explains (a face that wear exposed or moved inside the sphere). The spring
  // ignores it, so wear cannot kick (docs/validation.md, "Fresh faces cannot kick").
  double overlap_offset = 0.0;   // m
  double overlap = 0.0;          // m, wall contacts only: the geometric overlap at the last step
};

// Where one contact's springs live: pointers into the caller's storage (a ContactHistory, or the
// neighbour list's per-pair columns). A law touches only the springs it has, so the pointers of
// laws that are off may be null: a scene without rolling or torsion stores and streams neither.
struct SpringRef {
  Vec3* sliding = nullptr;
  Vec3* rolling = nullptr;
  double* torsion = nullptr;
};
inline SpringRef springs_of(ContactHistory& h) { return {&h.sliding, &h.rolling, &h.torsion}; }

struct ContactResult {
  Vec3 force_i;          // N, on particle i (minus this on the partner)
  Vec3 torque_i;         // N m, on i about its centre
  Vec3 torque_partner;   // N m, on the partner about its own centre (particles only)
  double normal_force;   // N, magnitude of the normal component (>= 0)
  Vec3 tangential_velocity;  // m/s, sliding velocity at the contact point
  double elastic_energy;     // J, stored in the normal and tangential springs (for energy checks)
};

// Linear spring-dashpot coefficients from collision time and restitution for a reduced mass:
// k = m (pi^2 + ln^2 e) / tc^2, c = -2 m ln e / tc  (Luding 2008, Granular Matter 10:235, eq. 7).
inline void linear_coefficients(double tc, double e, double m_eff, double& k, double& c) {
  const double le = std::log(e);
  k = m_eff * (M_PI * M_PI + le * le) / (tc * tc);
  c = -2.0 * m_eff * le / tc;
}

// Per-scene constants of the laws, computed once (logarithms and square roots out of the hot loop).
struct ContactConstants {
  double k_per_mass = 0, c_per_mass = 0;   // linear, per contact: k = m_eff * k_per_mass
  double k_ref = 0, c_ref = 0;             // linear, reference scaling
  double e_star = 0, g_star = 0;           // Hertz-Mindlin effective moduli (Pa)
  double damping_factor = 0;               // Hertz-Mindlin: -2 sqrt(5/6) beta
};
ContactConstants contact_constants(const ContactParams& p);
// Hertz effective modulus of two like spheres: 1/E* = 2 (1 - nu^2) / E (Johnson 1985, Contact Mechanics, section 4.2).
double hertz_effective_modulus(const ContactParams& p);
// Mindlin effective shear modulus of two like spheres: 1/G* = 2 (2 - nu) / G, G = E / (2 (1 + nu)) (Mindlin 1949).
double mindlin_effective_shear_modulus(const ContactParams& p);

// Which parts of the law a contact evaluation uses, as a type. AnyLaw reads every choice from the
// parameters at each call; FixedLaw has them as constants, so a force loop instantiated for the
// scene's law (dispatch_law) carries no branch on the law and the compiler schedules that law's
// arithmetic alone. Both run the same floating-point operations in the same order (the build
// forbids contraction into FMA), so they give the same results bit for bit.
struct AnyLaw {
  static bool hertz(const ContactParams& p) { return p.normal_model == NormalModel::HertzMindlin; }
  static bool per_contact(const ContactParams& p) { return p.linear_scaling == LinearScaling::PerContact; }
  static bool tangential(const ContactParams& p) { return p.has_tangential(); }
  static bool rolling(const ContactParams& p) { return p.has_rolling(); }
  static bool torsion(const ContactParams& p) { return p.has_torsion(); }
};
template <bool Hertz, bool PerContact, bool Tangential, bool Rolling, bool Torsion>
struct FixedLaw {
  static constexpr bool kHertz = Hertz, kPerContact = PerContact, kTangential = Tangential;
  static constexpr bool kRolling = Rolling, kTorsion = Torsion;
  static constexpr bool hertz(const ContactParams&) { return Hertz; }
  static constexpr bool per_contact(const ContactParams&) { return PerContact; }  // linear law only
  static constexpr bool tangential(const ContactParams&) { return Tangential; }
  static constexpr bool rolling(const ContactParams&) { return Rolling; }
  static constexpr bool torsion(const ContactParams&) { return Torsion; }
};

namespace detail {
template <class F>
void with_bool(bool b, F&& f) {
  if (b) f(std::true_type{});
  else f(std::false_type{});
}
}  // namespace detail

// Calls f(FixedLaw<...>{}) with the law of p: one instance of f per law shape (the linear law's
// two scalings, Hertz-Mindlin's one, each with or without sliding, rolling and torsion: 24).
template <class F>
void dispatch_law(const ContactParams& p, F&& f) {
  detail::with_bool(AnyLaw::hertz(p), [&](auto hertz) {
    auto rest = [&](auto per_contact) {
      detail::with_bool(p.has_tangential(), [&](auto tangential) {
        detail::with_bool(p.has_rolling(), [&](auto rolling) {
          detail::with_bool(p.has_torsion(), [&](auto torsion) {
            f(FixedLaw<decltype(hertz)::value, decltype(per_contact)::value, decltype(tangential)::value,
                      decltype(rolling)::value, decltype(torsion)::value>{});
          });
        });
      });
    };
    if constexpr (decltype(hertz)::value) rest(std::false_type{});
    else detail::with_bool(AnyLaw::per_contact(p), rest);
  });
}

// Evaluates normal, sliding, rolling and torsion forces for one contact and updates its springs.
// (Defined inline in contact_laws_impl.h.)
template <class Law>
inline ContactResult evaluate_contact_as(const ContactParams& p, const ContactConstants& k, const ContactGeometry& g,
                                         double dt, SpringRef s);
inline ContactResult evaluate_contact(const ContactParams& p, const ContactConstants& k, const ContactGeometry& g,
                                      double dt, SpringRef s) {
  return evaluate_contact_as<AnyLaw>(p, k, g, dt, s);
}
inline ContactResult evaluate_contact(const ContactParams& p, const ContactConstants& k, const ContactGeometry& g,
                                      double dt, ContactHistory& h) {
  return evaluate_contact(p, k, g, dt, springs_of(h));
}
// Convenience form that derives the constants first (tests, one-off evaluations).
inline ContactResult evaluate_contact(const ContactParams& p, const ContactGeometry& g, double dt,
                                      ContactHistory& h) {
  return evaluate_contact(p, contact_constants(p), g, dt, h);
}

}  // namespace tw

#include "contact_laws_impl.h"
