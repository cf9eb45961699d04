#pragma once
// The wall interface every wall type implements. Kept flat: concrete walls derive from Wall only
// and reuse geometry by composition (a wearable wall owns a TriangleMesh, it is not one).
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include "motion.h"
#include "state_io.h"
#include "wear.h"

namespace tw {

// One contact patch between a sphere and a wall, in the world frame.
struct WallTouch {
  Vec3 point;            // contact point on the wall surface (m)
  Vec3 normal;           // unit, from the wall towards the sphere centre
  double overlap = 0.0;  // m, > 0
  int64_t feature = -1;  // wall-defined id of the touched element (triangle, plane)
};

// How a wall's surface has changed since a mark (see Wall::mark_surface).
struct SurfaceChange {
  double travel_m = 0.0;  // bound on how far any surface point has moved (infinite: unknown)
  int64_t jumps = 0;      // changes that no distance bounds (triangles added outside the solid)
};

// Per-element fields a wall exposes for output (name -> one value per output cell).
struct WallField {
  std::string name;
  std::vector<double> values;
};

class Wall {
 public:
  virtual ~Wall() = default;
  virtual std::string kind() const = 0;

  // Called once per step, before contact detection, with the time of the force evaluation.
  void set_time(double t) { pose_ = pose_at(t); }
  const Pose& pose() const { return pose_; }
  void set_motion(const Motion& m) {
    motion_ = m;
    frame_changed();
  }
  const Motion& motion() const { return motion_; }
  // The body frame in the rest frame (identity unless the wall's placement rotation was kept out
  // of its geometry); the motion then moves the rest frame.
  void set_body_frame(const BodyFrame& f) {
    frame_ = f;
    frame_changed();
  }
  // Body frame = world frame at all times: a wall may then skip the frame change (asked per
  // sphere query, so it is kept rather than derived).
  bool pose_is_identity() const { return pose_identity_; }

  // Appends the contact patches of a sphere centred at x (world) with radius r: at most one per
  // contiguous patch. Must be thread-safe (called concurrently for different spheres). previous:
  // the feature this sphere touched on this wall at the last step (-1: none), a hint that lets a
  // wall skip its search (the triangle-mesh walls do), never a change of the result.
  virtual void touches_after(const Vec3& x, double r, int64_t previous, std::vector<WallTouch>& out) const = 0;
  // The same without a hint.
  void touches(const Vec3& x, double r, std::vector<WallTouch>& out) const { touches_after(x, r, -1, out); }
  // The time one contact with this wall takes in the particle pass (query and law), relative to an
  // analytic wall's. Only the split of the particles between threads reads it, never a result.
  virtual double contact_cost() const { return 1.0; }

  // Neighbour candidates. The simulation keeps, per particle, the walls that may touch it before the
  // next neighbour-list rebuild, and queries only those; what it needs from a wall is below. A wall
  // that overrides nothing is queried for every particle every step (always correct).
  //
  // may_reach: false only when no point of the surface lies within `reach` of the world point x.
  virtual bool may_reach(const Vec3& x, double reach) const { return true; }
  // Radius of a body-frame ball about `centre` that holds the whole surface (infinite when
  // unbounded): bounds how far surface points travel when the pose rotates.
  virtual double extent_about(const Vec3& centre) const { return std::numeric_limits<double>::infinity(); }
  // Geometry changes: mark_surface() starts counting them and returns a token, surface_change(token)
  // reports those since. A token that a later mark superseded reports an unknown (infinite) travel,
  // so two callers sharing a wall rebuild more often and never miss a move. Changes that only take
  // material away (the solid after is inside the solid before, as when a tetrahedral wall removes
  // elements) move no surface point closer to a particle outside and need not be counted. A wall
  // whose surface never changes keeps these defaults.
  virtual uint64_t mark_surface() { return 0; }
  virtual SurfaceChange surface_change(uint64_t since) const { return {}; }
  // True when may_reach is meaningful (the default answers "maybe" to everything).
  virtual bool has_reach_test() const { return false; }

  // Wear: walls that can wear take debris volumes; others ignore them.
  virtual bool wearable() const { return false; }
  virtual void deposit(const WallContactRecord& c, double debris_m3) {}
  // Contact statistics: a wall that wants them receives each of its contact records once per step,
  // serially after the forces, whether or not a wear law is set (mesh wall: per-triangle counts).
  virtual bool wants_contact_records() const { return wearable(); }
  virtual void record_contact(const WallContactRecord& c) {}
  // Called after every step (serially) so a wall can update its geometry on its own schedule.
  virtual void end_step(double t, int64_t step) {}

  // Output: a triangle surface in the world frame plus per-triangle fields.
  virtual void surface(std::vector<Vec3>& vertices, std::vector<Eigen::Vector3i>& triangles) const {}
  virtual std::vector<WallField> surface_fields() const { return {}; }

  // Everything a resumed run needs, bit for bit.
  virtual void save_state(StateWriter& w) const {}
  virtual void load_state(StateReader& r) {}

 protected:
  Motion motion_;
  Pose pose_;

 private:
  Pose pose_at(double t) const { return frame_identity_ ? motion_.pose(t) : compose(motion_.pose(t), frame_); }
  void frame_changed() {
    frame_identity_ = frame_.is_identity();
    pose_identity_ = frame_identity_ && motion_.is_static();
    pose_ = pose_at(0.0);
  }
  BodyFrame frame_;
  bool frame_identity_ = true, pose_identity_ = true;
};

}  // namespace tw
