#pragma once
// Material and contact-law parameters, validated once when a scene is built. Units in names.
#include <string>

namespace tw {

enum class NormalModel { LinearSpringDashpot, HertzMindlin };

// How the linear law turns collision time and restitution into stiffness and damping.
//  Reference: k and c are fixed, computed for a reference particle pair (two spheres of the
//             reference mass: reduced mass m/2), as MercuryDPM does in the thesis scene.
//  PerContact: k and c scale with each contact's reduced mass, so every contact (sphere-sphere of
//             any size, sphere-wall) has exactly the set collision time and restitution.
enum class LinearScaling { Reference, PerContact };

struct ContactParams {
  NormalModel normal_model = NormalModel::LinearSpringDashpot;

  // Linear spring-dashpot
  double collision_time_s = 1e-4;
  double restitution = 0.5;
  LinearScaling linear_scaling = LinearScaling::PerContact;
  double reference_mass_kg = 1.0;  // used by LinearScaling::Reference

  // Hertz-Mindlin
  double youngs_modulus_pa = 1e7;
  double poisson_ratio = 0.3;
  double hertz_reference_speed_m_s = 1.0;  // impact speed at which the Hertz collision time is quoted

  // Coulomb friction and its spring (stiffness and damping as fractions of the normal ones)
  double sliding_friction = 0.0;
  double tangential_stiffness_ratio = 2.0 / 7.0;
  double tangential_damping_ratio = 2.0 / 7.0;

  // Rolling and torsion resistance (off when the friction coefficient is zero)
  double rolling_friction = 0.0;
  double rolling_stiffness_ratio = 2.0 / 7.0;
  double rolling_damping_ratio = 2.0 / 7.0;
  double torsion_friction = 0.0;
  double torsion_stiffness_ratio = 2.0 / 7.0;
  double torsion_damping_ratio = 2.0 / 7.0;

  bool has_tangential() const { return sliding_friction > 0.0; }
  bool has_rolling() const { return rolling_friction > 0.0; }
  bool has_torsion() const { return torsion_friction > 0.0; }

  // Throws std::invalid_argument naming the field and its allowed range.
  void validate() const;
  // Collision time of a contact of reduced mass m_eff and reduced radius r_eff (Hertz: at the
  // reference speed), the time the default step is a fraction of (contact_limits.h).
  double collision_time(double m_eff, double r_eff) const;
};

// The default time step: this fraction of the collision time of the scene's stiffest pair contact.
// Velocity Verlet resolves a collision in 50 steps to well within 5% of its restitution.
inline constexpr double kDefaultDtFraction = 1.0 / 50.0;

}  // namespace tw
