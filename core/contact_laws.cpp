#include "contact_laws.h"

#include <cmath>

namespace tw {

ContactConstants contact_constants(const ContactParams& p) {
  ContactConstants k;
  linear_coefficients(p.collision_time_s, p.restitution, 1.0, k.k_per_mass, k.c_per_mass);
  linear_coefficients(p.collision_time_s, p.restitution, 0.5 * p.reference_mass_kg, k.k_ref, k.c_ref);
  k.e_star = hertz_effective_modulus(p);
  k.g_star = mindlin_effective_shear_modulus(p);
  const double le = std::log(p.restitution);
  const double beta = le / std::sqrt(le * le + M_PI * M_PI);
  k.damping_factor = -2.0 * std::sqrt(5.0 / 6.0) * beta;
  return k;
}

double hertz_effective_modulus(const ContactParams& p) {
  const double nu = p.poisson_ratio;
  return p.youngs_modulus_pa / (2.0 * (1.0 - nu * nu));
}

double mindlin_effective_shear_modulus(const ContactParams& p) {
  const double nu = p.poisson_ratio;
  return p.youngs_modulus_pa / (4.0 * (2.0 - nu) * (1.0 + nu));
}

}  // namespace tw
