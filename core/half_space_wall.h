#pragma once
// An infinite plane, or the intersection of several half-spaces (a convex solid such as the
// thesis's feed chute). The solid is { x : n_k . x <= c_k for all k } in the body frame; spheres
// outside it touch its boundary at the closest point.
#include <vector>

#include "wall.h"

namespace tw {

struct HalfSpace {
  Vec3 normal;     // unit outward normal (pointing out of the solid), body frame
  double offset;   // c in n . x <= c (m)
};

class HalfSpaceWall final : public Wall {
 public:
  explicit HalfSpaceWall(std::vector<HalfSpace> faces);
  std::string kind() const override { return "half_spaces"; }
  // No search to skip: `previous` is not used.
  void touches_after(const Vec3& x, double r, int64_t previous, std::vector<WallTouch>& out) const override;
  bool has_reach_test() const override { return true; }
  bool may_reach(const Vec3& x, double reach) const override;
  const std::vector<HalfSpace>& faces() const { return faces_; }
  // Drawing: the boundary clipped to a box (world frame), for output.
  void set_display_box(const Vec3& lo, const Vec3& hi) { box_lo_ = lo; box_hi_ = hi; }
  void surface(std::vector<Vec3>& vertices, std::vector<Eigen::Vector3i>& triangles) const override;

 private:
  std::vector<HalfSpace> faces_;
  Vec3 box_lo_ = Vec3::Constant(-1.0), box_hi_ = Vec3::Constant(1.0);
};

}  // namespace tw
