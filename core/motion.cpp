#include "motion.h"

#include <cmath>
#include <stdexcept>

namespace tw {
namespace {

struct LinearLaw final : TranslationLaw {
  double speed;
  explicit LinearLaw(double v) : speed(v) {}
  double offset(double t) const override { return speed * t; }
  double rate(double) const override { return speed; }
};

struct SineLaw final : TranslationLaw {
  double amplitude, omega;
  SineLaw(double a, double f) : amplitude(a), omega(2 * M_PI * f) {}
  double offset(double t) const override { return amplitude * std::sin(omega * t); }
  double rate(double t) const override { return amplitude * omega * std::cos(omega * t); }
};

// The jerking screen drive of the thesis scene (docs/validation.md, reference scenes): with theta = 2 pi f t and
// m = theta mod (pi + s), the offset rises as A (1 - cos m) for m < pi, then returns linearly to
// zero over the phase s: A (2 - 2 (m - pi) / s).
struct ScreenJerkLaw final : TranslationLaw {
  double amplitude, omega, s;
  ScreenJerkLaw(double a, double f, double s_) : amplitude(a), omega(2 * M_PI * f), s(s_) {}
  double phase(double t) const { return std::fmod(omega * t, M_PI + s); }
  double offset(double t) const override {
    const double m = phase(t);
    return m < M_PI ? amplitude * (1 - std::cos(m)) : amplitude * (2 - 2 * (m - M_PI) / s);
  }
  double rate(double t) const override {
    const double m = phase(t);
    return m < M_PI ? amplitude * std::sin(m) * omega : -2 * amplitude / s * omega;
  }
};

void need(bool ok, const char* what) {
  if (!ok) throw std::invalid_argument(what);
}

}  // namespace

std::shared_ptr<TranslationLaw> make_translation_law(const std::string& name, double amplitude_m,
                                                     double frequency_hz, double speed_m_s,
                                                     double return_phase_rad) {
  if (name == "none") return nullptr;
  if (name == "linear") return std::make_shared<LinearLaw>(speed_m_s);
  if (name == "sine") {
    need(frequency_hz > 0, "motion.frequency_hz: expected > 0 for law 'sine'");
    return std::make_shared<SineLaw>(amplitude_m, frequency_hz);
  }
  if (name == "screen_jerk") {
    need(frequency_hz > 0, "motion.frequency_hz: expected > 0 for law 'screen_jerk'");
    need(return_phase_rad > 0, "motion.return_phase_rad: expected > 0 for law 'screen_jerk'");
    return std::make_shared<ScreenJerkLaw>(amplitude_m, frequency_hz, return_phase_rad);
  }
  throw std::invalid_argument("motion.law: expected one of none, linear, sine, screen_jerk (got '" + name + "')");
}

Pose Motion::pose(double t) const {
  Pose p;
  p.centre = centre;
  const double angle = initial_angle_rad + angular_speed_rad_s * t;
  if (angle != 0.0) p.rotation = Eigen::AngleAxisd(angle, axis).toRotationMatrix();
  p.angular_velocity = angular_speed_rad_s * axis;
  if (law) {
    p.translation = direction * law->offset(t);
    p.velocity = direction * law->rate(t);
  }
  return p;
}

Pose compose(const Pose& m, const BodyFrame& f) {
  // x_world = c_m + R_m (c_f + R_f (x_b - c_f) - c_m) + t_m
  //         = c_f + R_m R_f (x_b - c_f) + [(I - R_m)(c_m - c_f) + t_m]: a pose about c_f.
  Pose p;
  const Vec3 arm = m.centre - f.centre;
  p.centre = f.centre;
  p.rotation = m.rotation * f.rotation;
  p.translation = arm - m.rotation * arm + m.translation;
  p.velocity = m.velocity - m.angular_velocity.cross(m.rotation * arm);  // d/dt of the translation
  p.angular_velocity = m.angular_velocity;
  return p;
}

}  // namespace tw
