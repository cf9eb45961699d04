#pragma once
// A rigid triangle-mesh wall: a TriangleMesh in the wall's body frame moved by the wall's Pose.
// Contacts take the sphere centre into the body frame and bring the touches back to the world, so
// prescribed motion never moves a vertex. Per triangle it accumulates how often it was touched and
// the normal force it carried, for output (the wall itself never wears).
#include <string>
#include <vector>

#include "triangle_mesh.h"
#include "wall.h"

namespace tw {

class MeshWall final : public Wall {
 public:
  explicit MeshWall(TriangleMesh mesh);
  // vertices #V x 3 (m, body frame), triangles #T x 3 (counter-clockwise seen from the particles).
  MeshWall(std::vector<Vec3> vertices, std::vector<Vec3i> triangles,
           const TriangleMeshOptions& options = TriangleMeshOptions());

  std::string kind() const override { return "mesh"; }
  void touches_after(const Vec3& x, double r, int64_t previous, std::vector<WallTouch>& out) const override;
  double contact_cost() const override { return mesh_.contact_cost(); }
  bool has_reach_test() const override { return true; }
  bool may_reach(const Vec3& x, double reach) const override { return mesh_.may_reach(pose_.to_body(x), reach); }
  double extent_about(const Vec3& centre) const override { return mesh_.extent_about(centre); }
  // Edits through mesh() between runs: moves count as travel, added triangles as jumps.
  uint64_t mark_surface() override { return mesh_.start_window(); }
  SurfaceChange surface_change(uint64_t since) const override {
    return {mesh_.travel_since(since), mesh_.added_since(since)};
  }

  // Contact statistics: every contact record of this wall (serially, after the forces).
  bool wants_contact_records() const override { return true; }
  void record_contact(const WallContactRecord& c) override;
  void reset_fields();

  // World-frame surface: every vertex (moved by the pose) and the live triangles.
  void surface(std::vector<Vec3>& vertices, std::vector<Eigen::Vector3i>& triangles) const override;
  // Per live triangle, in the order of surface(): contact_count (contact-steps), normal_force_sum_n
  // (sum over contact-steps of |F_n|, N) and normal_impulse_n_s (sum of |F_n| dt, N s).
  std::vector<WallField> surface_fields() const override;

  void save_state(StateWriter& w) const override;
  void load_state(StateReader& r) override;

  const TriangleMesh& mesh() const { return mesh_; }
  // For edits of a rigid wall between runs (the fields follow triangle ids).
  TriangleMesh& mesh() { return mesh_; }
  const std::vector<double>& contact_count() const { return count_; }
  const std::vector<double>& normal_force_sum() const { return force_sum_; }
  const std::vector<double>& normal_impulse() const { return impulse_; }

 private:
  TriangleMesh mesh_;
  std::vector<double> count_, force_sum_, impulse_;  // per triangle slot
};

}  // namespace tw
