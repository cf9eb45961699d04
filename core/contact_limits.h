#pragma once
// What the contact law and the integrator allow, as numbers (callers turn them into messages): the
// collision time, the deepest overlap of an impact, the largest stable time step and the largest
// time step at which a collision creates no energy, for one sphere on a wall or on an equal sphere.
//
// The integrator (simulation.cpp) is velocity Verlet whose forces at step n+1 see the half-kicked
// velocity v + dt/2m F_n, so the dashpot lags half a step:
//     v_h = v + dt/(2m) F;  x' = x + dt v_h;  F' = -K x' - C v_h;  v' = v_h + dt/(2m) F'
// For linear springs (stiffness K, damping C, compliance A = G M^-1 G^T) one step is a linear map of
// (x, v, F); it is stable while its spectral radius is at most 1. For one mode (omega, zeta) that is
// dt <= 2 (sqrt(1 + zeta^2) - zeta) / omega, the bound of central differences with damping. The
// modes are the normal spring and, with friction, the tangential and rolling springs (the sphere's
// rotation couples them) and the torsion spring. Hertz-Mindlin springs stiffen with depth: they are
// taken at the deepest overlap of an impact at the given speed.
//
// A collision resolved in a few steps starts with an overlap of up to v dt and its dashpot acts on
// a lagged velocity; both can return a sphere faster than it came. replay_restitution integrates a
// head-on collision with the engine's scheme and law over onsets spread evenly across one step.
#include <cmath>
#include <vector>

#include "contact_params.h"

namespace tw {

// A collision may return at most this much faster than it came (+2% energy): the discrete onset of
// an elastic contact (e = 1) stays within it up to dt ~ tc/6; dissipative contacts fail abruptly.
inline constexpr double kEnergyTolerance = 1e-2;
inline constexpr int kOnsetPhases = 64;   // onsets spread evenly over one step in the replay

// A sphere on a wall (pair = false: infinite mass and radius) or on an equal sphere.
struct SphereContact {
  double radius_m = 0.0;
  double density_kg_m3 = 0.0;
  bool pair = false;
  double mass_kg() const { return density_kg_m3 * 4.0 / 3.0 * M_PI * radius_m * radius_m * radius_m; }
  double inertia_kg_m2() const { return 0.4 * mass_kg() * radius_m * radius_m; }  // solid sphere
  double eff_mass_kg() const { return pair ? 0.5 * mass_kg() : mass_kg(); }
  double eff_radius_m() const { return pair ? 0.5 * radius_m : radius_m; }
  // Overlap at which the centre reaches the wall's surface (wall) or the two centres meet (pair):
  // beyond it the contact normal flips and the sphere passes through.
  double crossing_overlap_m() const { return pair ? 2.0 * radius_m : radius_m; }
};

// The spring (or coupled pair of springs) whose mode sets a stability limit.
enum class LimitingSpring { Normal, TangentialRolling, Torsion };

struct StabilityLimit {
  double dt_s = 0.0;
  LimitingSpring spring = LimitingSpring::Normal;
};

// Duration of a binary collision at an impact speed (the speed matters for Hertz only).
double collision_time_at(const ContactParams& p, double eff_mass_kg, double eff_radius_m, double speed_m_s);

// Deepest overlap of a head-on impact. Linear: v / omega0 (the undamped bound); Hertz:
// (15 m v^2 / (16 E* sqrt(R)))^(2/5), the energy balance of F = 4/3 E* sqrt(R) d^1.5.
double impact_overlap(const ContactParams& p, double eff_mass_kg, double eff_radius_m, double speed_m_s);

// Largest stable dt of the contact's springs, and which spring sets it.
StabilityLimit stability_limit(const ContactParams& p, const SphereContact& c, double speed_m_s);
bool is_stable(const ContactParams& p, const SphereContact& c, double dt, double speed_m_s);

// Rebound / impact speed of a head-on normal collision at speed_m_s for `phases` onsets spread
// evenly across one step (gap before the first contact step in (0, v dt]); 0 for a contact that
// never ends (damping holds it).
std::vector<double> replay_restitution(const ContactParams& p, const SphereContact& c, double dt, double speed_m_s,
                                       int phases = kOnsetPhases);
bool energy_safe(const ContactParams& p, const SphereContact& c, double dt, double speed_m_s);
// Largest dt below which no replayed collision comes back faster than 1 + kEnergyTolerance times its
// impact speed.
double energy_safe_limit(const ContactParams& p, const SphereContact& c, double speed_m_s);

}  // namespace tw
