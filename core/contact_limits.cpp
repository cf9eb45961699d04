#include "contact_limits.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <limits>

#include "contact_laws.h"

namespace tw {

namespace {

using Mat = Eigen::MatrixXd;

constexpr double kRadiusTolerance = 1e-9;   // spectral radius above 1 + this is unstable (rigid modes sit at 1)

bool hertz(const ContactParams& p) { return p.normal_model == NormalModel::HertzMindlin; }

// (k, c) of the linear law for a reduced mass (per contact) or the reference pair.
void linear_kc(const ContactParams& p, double m_eff, double& k, double& c) {
  const double m = p.linear_scaling == LinearScaling::PerContact ? m_eff : 0.5 * p.reference_mass_kg;
  linear_coefficients(p.collision_time_s, p.restitution, m, k, c);
}

// Normal stiffness and damping, and the bases the tangential, rolling and torsion springs scale
// (linear: the normal ones; Hertz: Mindlin's St and its damping), at the deepest overlap of an impact
// at speed_m_s for Hertz (the stiffest moment). As contact_laws_impl.h evaluates them.
struct Stiffness { double kn, cn, kb, cb; };
Stiffness stiffness(const ContactParams& p, const SphereContact& c, double speed_m_s) {
  const double m = c.eff_mass_kg();
  if (!hertz(p)) {
    double k, cc;
    linear_kc(p, m, k, cc);
    return {k, cc, k, cc};
  }
  const ContactConstants kk = contact_constants(p);
  const double sq = std::sqrt(c.eff_radius_m() * impact_overlap(p, m, c.eff_radius_m(), speed_m_s));
  const double sn = 2.0 * kk.e_star * sq, st = 8.0 * kk.g_star * sq;   // sn = dF/dd of the Hertz force
  return {sn, kk.damping_factor * std::sqrt(sn * m), st, kk.damping_factor * std::sqrt(st * m)};
}

// Springs with compliance A (x'' = A F), stiffness K and damping C.
struct SpringSystem { LimitingSpring spring; Mat A, K, C; };

// The springs a contact uses. Compliances A = G M^-1 G^T from the contact kinematics over the
// degrees of freedom (v, omega) of each sphere along one tangent.
std::vector<SpringSystem> spring_systems(const ContactParams& p, const SphereContact& c, double speed_m_s) {
  const double m = c.mass_kg(), inertia = c.inertia_kg_m2(), r = c.radius_m, a = c.eff_radius_m();
  const Stiffness s = stiffness(p, c, speed_m_s);
  std::vector<SpringSystem> out;
  out.push_back({LimitingSpring::Normal, Mat::Constant(1, 1, 1.0 / c.eff_mass_kg()), Mat::Constant(1, 1, s.kn),
                 Mat::Constant(1, 1, s.cn)});
  const bool lin = !hertz(p);
  std::vector<std::vector<double>> rows;
  std::vector<double> ks, cs;
  if (p.sliding_friction > 0) {   // v_t = v_i - v_j - r_i w_i - r_j w_j
    rows.push_back(c.pair ? std::vector<double>{1.0, -r, -1.0, -r} : std::vector<double>{1.0, -r});
    ks.push_back(lin ? p.tangential_stiffness_ratio * s.kb : s.kb);
    cs.push_back(lin ? p.tangential_damping_ratio * s.cb : s.cb);
  }
  if (p.rolling_friction > 0) {   // v_r = -a' (w_i - w_j)
    rows.push_back(c.pair ? std::vector<double>{0.0, -a, 0.0, a} : std::vector<double>{0.0, -a});
    ks.push_back(p.rolling_stiffness_ratio * s.kb);
    cs.push_back(p.rolling_damping_ratio * s.cb);
  }
  if (!rows.empty()) {
    const int dof = c.pair ? 4 : 2, n = static_cast<int>(rows.size());
    Eigen::VectorXd minv(dof);
    if (c.pair) minv << 1 / m, 1 / inertia, 1 / m, 1 / inertia;
    else minv << 1 / m, 1 / inertia;
    Mat g(n, dof), kd = Mat::Zero(n, n), cd = Mat::Zero(n, n);
    for (int i = 0; i < n; ++i) {
      for (int j = 0; j < dof; ++j) g(i, j) = rows[i][j];
      kd(i, i) = ks[i];
      cd(i, i) = cs[i];
    }
    out.push_back({LimitingSpring::TangentialRolling, g * minv.asDiagonal() * g.transpose(), kd, cd});
  }
  if (p.torsion_friction > 0) {   // v_o = a' (w_i - w_j) . n
    const double comp = a * a * (c.pair ? 2.0 / inertia : 1.0 / inertia);
    out.push_back({LimitingSpring::Torsion, Mat::Constant(1, 1, comp),
                   Mat::Constant(1, 1, p.torsion_stiffness_ratio * s.kb),
                   Mat::Constant(1, 1, p.torsion_damping_ratio * s.cb)});
  }
  return out;
}

// One step of the scheme (see the header) as a matrix on (x, v, F).
Mat step_map(const SpringSystem& s, double dt) {
  const Eigen::Index n = s.K.rows();
  const Mat eye = Mat::Identity(n, n), zero = Mat::Zero(n, n);
  Mat vh(n, 3 * n), x0(n, 3 * n);
  vh << zero, eye, 0.5 * dt * s.A;
  x0 << eye, zero, zero;
  const Mat x1 = x0 + dt * vh;
  const Mat f1 = -s.K * x1 - s.C * vh;
  const Mat v1 = vh + 0.5 * dt * s.A * f1;
  Mat out(3 * n, 3 * n);
  out << x1, v1, f1;
  // Similar matrix (same eigenvalues) in units where every entry is O(1): velocities times dt,
  // forces over the stiffest spring. Unscaled, forces (~ k) and positions differ by ~1e6 and the
  // eigenvalues of the undamped modes, on the unit circle, come out off it by more than the tolerance.
  const double unit[3] = {1.0, 1.0 / dt, s.K.diagonal().maxCoeff()};
  for (int a = 0; a < 3; ++a)
    for (int b = 0; b < 3; ++b) out.block(a * n, b * n, n, n) *= unit[b] / unit[a];
  return out;
}

bool stable(const SpringSystem& s, double dt) {
  const Eigen::EigenSolver<Mat> es(step_map(s, dt), false);
  return es.eigenvalues().cwiseAbs().maxCoeff() <= 1.0 + kRadiusTolerance;
}

// Largest stable dt (bisection; the undamped bound 2 / omega_max brackets it from above).
double stable_limit(const SpringSystem& s) {
  const Eigen::EigenSolver<Mat> es(s.A * s.K, false);
  const double w_max = std::sqrt(es.eigenvalues().real().maxCoeff());
  double lo = 0.0, hi = 2.0 / w_max * (1 + 1e-9);
  for (int i = 0; i < 60; ++i) {
    const double mid = 0.5 * (lo + hi);
    (stable(s, mid) ? lo : hi) = mid;
  }
  return lo;
}

}  // namespace

// Linear per contact: the set collision time; reference scaling: damped half period
// pi / sqrt(k/m - (c/2m)^2) (Luding 2008, Granular Matter 10:235, eq. 6); Hertz at impact speed v:
// 2.87 (m*^2 / (R* E*^2 v))^(1/5) (Johnson 1985, Contact Mechanics, eq. 11.24).
double collision_time_at(const ContactParams& p, double m_eff, double r_eff, double speed_m_s) {
  if (p.normal_model == NormalModel::LinearSpringDashpot) {
    if (p.linear_scaling == LinearScaling::PerContact) return p.collision_time_s;
    double k, c;
    linear_coefficients(p.collision_time_s, p.restitution, 0.5 * p.reference_mass_kg, k, c);
    const double w2 = k / m_eff - (c / (2 * m_eff)) * (c / (2 * m_eff));
    return w2 > 0 ? M_PI / std::sqrt(w2) : p.collision_time_s;
  }
  const double e_star = hertz_effective_modulus(p);
  return 2.87 * std::pow(m_eff * m_eff / (r_eff * e_star * e_star * speed_m_s), 0.2);
}

// Linear: v / sqrt(k/m); Hertz: energy balance of F = 4/3 E* sqrt(R) d^1.5 (Johnson 1985, section 11.4).
double impact_overlap(const ContactParams& p, double m_eff, double r_eff, double v) {
  if (hertz(p))
    return std::pow(15.0 * m_eff * v * v / (16.0 * hertz_effective_modulus(p) * std::sqrt(r_eff)), 0.4);
  double k, c;
  linear_kc(p, m_eff, k, c);
  return v / std::sqrt(k / m_eff);
}

// Spectral radius of the step map over bisection (Belytschko, Liu & Moran 2000, Nonlinear Finite
// Elements for Continua and Structures, section 6.2: one damped mode gives 2 (sqrt(1 + z^2) - z) / w).
StabilityLimit stability_limit(const ContactParams& p, const SphereContact& c, double speed_m_s) {
  StabilityLimit best{std::numeric_limits<double>::infinity(), LimitingSpring::Normal};
  for (const SpringSystem& s : spring_systems(p, c, speed_m_s)) {
    const double dt = stable_limit(s);
    if (dt < best.dt_s) best = {dt, s.spring};
  }
  return best;
}

bool is_stable(const ContactParams& p, const SphereContact& c, double dt, double speed_m_s) {
  for (const SpringSystem& s : spring_systems(p, c, speed_m_s))
    if (!stable(s, dt)) return false;
  return true;
}

// The engine's scheme and force law (contact_laws_impl.h) on one head-on normal collision.
std::vector<double> replay_restitution(const ContactParams& p, const SphereContact& c, double dt, double v0,
                                       int phases) {
  const double m = c.eff_mass_kg(), r = c.eff_radius_m();
  const ContactConstants kk = contact_constants(p);
  double k = 0, cc = 0;
  if (!hertz(p)) linear_kc(p, m, k, cc);
  const double tc = collision_time_at(p, m, r, v0);
  const long steps = static_cast<long>(8 * tc / dt) + 20;
  std::vector<double> out(phases, 0.0);   // a contact that never ends returns nothing: restitution 0
  for (int ph = 0; ph < phases; ++ph) {
    double x = v0 * dt * (ph + 1.0) / phases;   // gap to the wall; overlap d = -x
    double v = -v0, f = 0.0;
    bool touched = false;
    for (long s = 0; s < steps; ++s) {
      const double vh = v + 0.5 * dt * f / m;
      x = x + dt * vh;
      const double d = -x;
      const bool inside = d > 0;
      if (!inside) f = 0.0;
      else if (hertz(p)) {
        const double sq = std::sqrt(r * d);
        const double kn = 4.0 / 3.0 * kk.e_star * sq, cn = kk.damping_factor * std::sqrt(2.0 * kk.e_star * sq * m);
        f = std::max(kn * d - cn * vh, 0.0);
      } else {
        f = k * d - cc * vh;   // the linear law keeps its full dashpot, also the pull before separation
      }
      v = vh + 0.5 * dt * f / m;
      touched |= inside;
      if (touched && !inside) {
        out[ph] = v / v0;
        break;
      }
    }
  }
  return out;
}

bool energy_safe(const ContactParams& p, const SphereContact& c, double dt, double speed_m_s) {
  const std::vector<double> e = replay_restitution(p, c, dt, speed_m_s);
  return *std::max_element(e.begin(), e.end()) <= 1.0 + kEnergyTolerance;
}

// The first failing step of a scan in 2% steps of the collision time, refined by bisection against
// the last safe one (the gain is not monotone in dt).
double energy_safe_limit(const ContactParams& p, const SphereContact& c, double speed_m_s) {
  const double tc = collision_time_at(p, c.eff_mass_kg(), c.eff_radius_m(), speed_m_s);
  double safe = 0.0;
  for (int i = 0; i < 33; ++i) {   // fractions 0.01, 0.03, ..., 0.65
    const double frac = 0.01 + 0.02 * i;
    if (!energy_safe(p, c, frac * tc, speed_m_s)) {
      double lo = safe, hi = frac * tc;
      for (int j = 0; j < 30; ++j) {
        const double mid = 0.5 * (lo + hi);
        (energy_safe(p, c, mid, speed_m_s) ? lo : hi) = mid;
      }
      return lo;
    }
    safe = frac * tc;
  }
  return safe;
}

}  // namespace tw
