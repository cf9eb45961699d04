#include "mesh_wall.h"

#include <stdexcept>

namespace tw {

MeshWall::MeshWall(TriangleMesh mesh) : mesh_(std::move(mesh)) { reset_fields(); }

MeshWall::MeshWall(std::vector<Vec3> vertices, std::vector<Vec3i> triangles, const TriangleMeshOptions& options)
    : mesh_(std::move(vertices), std::move(triangles), options) {
  reset_fields();
}

void MeshWall::touches_after(const Vec3& x, double r, int64_t previous, std::vector<WallTouch>& out) const {
  if (pose_is_identity()) {  // body frame = world frame
    mesh_.touches(x, r, previous, out);
    return;
  }
  const size_t first = out.size();
  mesh_.touches(pose_.to_body(x), r, previous, out);
  for (size_t k = first; k < out.size(); ++k) {
    out[k].point = pose_.to_world(out[k].point);
    out[k].normal = pose_.dir_to_world(out[k].normal);
  }
}

void MeshWall::reset_fields() {
  const size_t n = static_cast<size_t>(mesh_.triangle_slots());
  count_.assign(n, 0.0);
  force_sum_.assign(n, 0.0);
  impulse_.assign(n, 0.0);
}

void MeshWall::record_contact(const WallContactRecord& c) {
  if (c.feature < 0 || c.feature >= mesh_.triangle_slots())
    throw std::out_of_range("mesh wall: contact names triangle " + std::to_string(c.feature) + " of " +
                            std::to_string(mesh_.triangle_slots()));
  const size_t t = static_cast<size_t>(c.feature);
  if (t >= count_.size()) {  // triangles added through mesh() since the fields were sized
    count_.resize(mesh_.triangle_slots(), 0.0);
    force_sum_.resize(mesh_.triangle_slots(), 0.0);
    impulse_.resize(mesh_.triangle_slots(), 0.0);
  }
  count_[t] += 1.0;
  force_sum_[t] += c.normal_force;
  impulse_[t] += c.normal_force * c.dt;
}

void MeshWall::surface(std::vector<Vec3>& vertices, std::vector<Eigen::Vector3i>& triangles) const {
  const auto& xb = mesh_.vertices();
  vertices.resize(xb.size());
  for (size_t v = 0; v < xb.size(); ++v) vertices[v] = pose_.to_world(xb[v]);
  std::vector<int> ids;
  mesh_.live_triangles(triangles, ids);
}

std::vector<WallField> MeshWall::surface_fields() const {
  std::vector<Vec3i> tris;
  std::vector<int> ids;
  mesh_.live_triangles(tris, ids);
  WallField count{"contact_count", {}}, force{"normal_force_sum_n", {}}, impulse{"normal_impulse_n_s", {}};
  count.values.reserve(ids.size());
  force.values.reserve(ids.size());
  impulse.values.reserve(ids.size());
  for (int t : ids) {
    const bool known = static_cast<size_t>(t) < count_.size();
    count.values.push_back(known ? count_[t] : 0.0);
    force.values.push_back(known ? force_sum_[t] : 0.0);
    impulse.values.push_back(known ? impulse_[t] : 0.0);
  }
  return {std::move(count), std::move(force), std::move(impulse)};
}

void MeshWall::save_state(StateWriter& w) const {
  w.tag("mesh_wall");
  mesh_.save_state(w);
  w.put_vector(count_);
  w.put_vector(force_sum_);
  w.put_vector(impulse_);
}

void MeshWall::load_state(StateReader& r) {
  r.expect_tag("mesh_wall");
  mesh_.load_state(r);
  r.get_vector(count_);
  r.get_vector(force_sum_);
  r.get_vector(impulse_);
}

}  // namespace tw
