#pragma once
// Rigid prescribed motion of a wall. A wall's geometry lives in its own (body) frame; the motion
// maps body to world at time t:  x_world = centre + R(t) (x_body - centre) + direction * offset(t).
// Contacts are found by taking the particle into the body frame, never by moving vertices.
#include <memory>
#include <string>
#include <vector>

#include "state_io.h"
#include "vec.h"

namespace tw {

struct Pose {
  Mat3 rotation = Mat3::Identity();
  Vec3 translation = Vec3::Zero();      // direction * offset(t)
  Vec3 centre = Vec3::Zero();           // rotation centre (body and world)
  Vec3 velocity = Vec3::Zero();         // d(translation)/dt
  Vec3 angular_velocity = Vec3::Zero(); // world frame

  Vec3 to_body(const Vec3& x) const { return centre + rotation.transpose() * (x - translation - centre); }
  Vec3 to_world(const Vec3& xb) const { return centre + rotation * (xb - centre) + translation; }
  Vec3 dir_to_world(const Vec3& v) const { return rotation * v; }
  Vec3 dir_to_body(const Vec3& v) const { return rotation.transpose() * v; }
  // Velocity of the wall material at a world point.
  Vec3 velocity_at(const Vec3& x) const { return velocity + angular_velocity.cross(x - centre - translation); }
};

// A wall's body frame in its rest frame: x_rest = centre + rotation (x_body - centre). A meshed
// wall's placement rotation lives here rather than in its vertices, so that its mesh is indexed in
// the frame it was authored in: a face that is flat and axis-aligned there (a tilted screen bar's
// top face) keeps tight boxes and flat cells in the contact grid instead of the loose boxes of a
// rotated triangle (the cost of a contact query follows the triangles it must look at).
struct BodyFrame {
  Mat3 rotation = Mat3::Identity();
  Vec3 centre = Vec3::Zero();
  bool is_identity() const { return rotation == Mat3::Identity(); }
};

// The pose of a body frame carried by a motion's pose (body -> rest -> world).
Pose compose(const Pose& motion_pose, const BodyFrame& frame);

// Translation offset as a function of time along a fixed direction. A small registry keyed by name.
struct TranslationLaw {
  virtual ~TranslationLaw() = default;
  virtual double offset(double t) const = 0;
  virtual double rate(double t) const = 0;
};

// Builds a translation law by name: "none", "linear" {speed}, "sine" {amplitude, frequency},
// "screen_jerk" {amplitude, frequency, return_fraction s} (thesis section 6; docs/validation.md).
// Throws std::invalid_argument naming the parameter that is wrong.
std::shared_ptr<TranslationLaw> make_translation_law(const std::string& name, double amplitude_m,
                                                     double frequency_hz, double speed_m_s,
                                                     double return_phase_rad);

struct Motion {
  Vec3 direction = Vec3::UnitX();              // unit
  std::shared_ptr<TranslationLaw> law;         // null: no translation
  Vec3 centre = Vec3::Zero();                  // rotation centre
  Vec3 axis = Vec3::UnitZ();                   // unit rotation axis
  double angular_speed_rad_s = 0.0;            // constant
  double initial_angle_rad = 0.0;

  bool is_static() const { return !law && angular_speed_rad_s == 0.0 && initial_angle_rad == 0.0; }
  Pose pose(double t) const;
};

}  // namespace tw
