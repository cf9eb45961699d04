#include "contact_params.h"

#include <cmath>
#include <stdexcept>
#include <string>

#include "contact_limits.h"

namespace tw {

static void require(bool ok, const char* field, const char* expected, double got) {
  if (!ok)
    throw std::invalid_argument(std::string("contact.") + field + ": expected " + expected +
                                " (got " + std::to_string(got) + ")");
}

void ContactParams::validate() const {
  if (normal_model == NormalModel::LinearSpringDashpot) {
    require(collision_time_s > 0 && std::isfinite(collision_time_s), "collision_time_s", "> 0", collision_time_s);
    require(restitution > 0 && restitution <= 1, "restitution", "in (0, 1]", restitution);
    require(reference_mass_kg > 0, "reference_mass_kg", "> 0", reference_mass_kg);
  } else {
    require(youngs_modulus_pa > 0, "youngs_modulus_pa", "> 0", youngs_modulus_pa);
    require(poisson_ratio > -1 && poisson_ratio < 0.5, "poisson_ratio", "in (-1, 0.5)", poisson_ratio);
    require(restitution > 0 && restitution <= 1, "restitution", "in (0, 1]", restitution);
    require(hertz_reference_speed_m_s > 0, "hertz_reference_speed_m_s", "> 0", hertz_reference_speed_m_s);
  }
  require(sliding_friction >= 0, "sliding_friction", ">= 0", sliding_friction);
  require(rolling_friction >= 0, "rolling_friction", ">= 0", rolling_friction);
  require(torsion_friction >= 0, "torsion_friction", ">= 0", torsion_friction);
  for (auto [v, n] : {std::pair{tangential_stiffness_ratio, "tangential_stiffness_ratio"},
                      std::pair{rolling_stiffness_ratio, "rolling_stiffness_ratio"},
                      std::pair{torsion_stiffness_ratio, "torsion_stiffness_ratio"}})
    require(v > 0, n, "> 0", v);
  for (auto [v, n] : {std::pair{tangential_damping_ratio, "tangential_damping_ratio"},
                      std::pair{rolling_damping_ratio, "rolling_damping_ratio"},
                      std::pair{torsion_damping_ratio, "torsion_damping_ratio"}})
    require(v >= 0, n, ">= 0", v);
}

double ContactParams::collision_time(double m_eff, double r_eff) const {
  return collision_time_at(*this, m_eff, r_eff, hertz_reference_speed_m_s);
}

}  // namespace tw
