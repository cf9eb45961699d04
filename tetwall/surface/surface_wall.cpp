#include "surface_wall.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstring>
#include <numeric>
#include <stdexcept>
#include <string>
#include <unordered_map>

#include "core/boundaries.h"

namespace tw {

namespace {

// Barycentric weights of the point of triangle (a, b, c) closest to p; all >= 0, summing to 1
// (Ericson, Real-Time Collision Detection, 2005, section 5.1.5). The thesis weights by the areas of
// the sub-triangles of the contact point on the wall (section 5.2.1); for a point on the triangle
// that is the same, and a contact on an edge or corner gets the weights of its closest point.
Vec3 closest_point_weights(const Vec3& p, const Vec3& a, const Vec3& b, const Vec3& c) {
  const Vec3 ab = b - a, ac = c - a, ap = p - a;
  const double d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0.0 && d2 <= 0.0) return Vec3(1, 0, 0);
  const Vec3 bp = p - b;
  const double d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0.0 && d4 <= d3) return Vec3(0, 1, 0);
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0) {
    const double v = d1 / (d1 - d3);
    return Vec3(1 - v, v, 0);
  }
  const Vec3 cp = p - c;
  const double d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0.0 && d5 <= d6) return Vec3(0, 0, 1);
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0) {
    const double w = d2 / (d2 - d6);
    return Vec3(1 - w, 0, w);
  }
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0) {
    const double w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
    return Vec3(0, 1 - w, w);
  }
  const double denom = 1.0 / (va + vb + vc);
  const double v = vb * denom, w = vc * denom;
  return Vec3(1 - v - w, v, w);
}

}  // namespace

SurfaceWall::SurfaceWall(std::vector<Vec3> vertices, std::vector<Vec3i> triangles, SurfaceWallParams params)
    : params_(std::move(params)) {
  // The connectivity never changes, so a solver may keep what it derived from it between updates.
  static std::atomic<uint64_t> walls_made{0};
  connectivity_id_ = ++walls_made;
  if (params_.update_interval_steps < 1)
    throw std::invalid_argument("surface wall: update_interval_steps must be >= 1, got " +
                                std::to_string(params_.update_interval_steps));
  if (vertices.empty() || triangles.empty())
    throw std::invalid_argument("surface wall: the mesh needs at least one triangle");
  solver_ = make_displacement_solver(params_.solver, params_.thesis, params_.exact);
  const int nv = static_cast<int>(vertices.size());
  adjacency_ = build_vertex_triangles(nv, triangles);  // validates the indices
  vertex_normal0_.assign(nv, Vec3::Zero());
  for (size_t t = 0; t < triangles.size(); ++t) {
    const Vec3i& tri = triangles[t];
    const Vec3 n = (vertices[tri[1]] - vertices[tri[0]]).cross(vertices[tri[2]] - vertices[tri[0]]);
    if (!(n.norm() > 0.0))
      throw std::invalid_argument("surface wall: triangle " + std::to_string(t) + " is degenerate (zero area)");
    for (int k = 0; k < 3; ++k) vertex_normal0_[tri[k]] += n;  // area-weighted
  }
  for (auto& n : vertex_normal0_)
    if (n.norm() > 0.0) n.normalize();
  original_ = vertices;
  triangles_ = triangles;
  mesh_ = TriangleMesh(std::move(vertices), std::move(triangles));
  group_of_.assign(nv, -1);
  pending_.assign(nv, Vec3::Zero());
  scratch_.assign(nv, Vec3::Zero());
  offset_.assign(nv, Vec3::Zero());
  touched_flag_.assign(nv, 0);
  triangle_debris_.assign(triangles_.size(), 0.0);
  triangle_mark_.reserve_ids(triangles_.size());
  vertex_mark_.reserve_ids(nv);
}

// ------------------------------------------------------------------------------------------------
// periodic companions

void SurfaceWall::set_periodic_companions(const std::vector<std::pair<int, int>>& pairs) {
  const int nv = mesh_.vertex_count();
  for (const auto& [a, b] : pairs)
    if (a < 0 || b < 0 || a >= nv || b >= nv || a == b)
      throw std::invalid_argument("surface wall: periodic companion pair (" + std::to_string(a) + ", " +
                                  std::to_string(b) + ") must name two different vertices in [0, " +
                                  std::to_string(nv) + ")");
  pairs_ = pairs;
  // Groups are the connected components of the pair graph (union-find, path halving).
  std::vector<int> parent(nv);
  std::iota(parent.begin(), parent.end(), 0);
  auto find = [&](int x) {
    while (parent[x] != x) x = parent[x] = parent[parent[x]];
    return x;
  };
  for (const auto& [a, b] : pairs_) parent[find(a)] = find(b);
  std::unordered_map<int, int> root_group;
  std::vector<int> in_pair(nv, 0);
  for (const auto& [a, b] : pairs_) in_pair[a] = in_pair[b] = 1;
  groups_.clear();
  group_of_.assign(nv, -1);
  for (int v = 0; v < nv; ++v) {  // ascending, so every group's member list is ascending
    if (!in_pair[v]) continue;
    auto [it, fresh] = root_group.try_emplace(find(v), static_cast<int>(groups_.size()));
    if (fresh) groups_.emplace_back();
    groups_[it->second].push_back(v);
    group_of_[v] = it->second;
  }
}

int SurfaceWall::find_periodic_companions(int axis, double period_m, double tolerance_m) {
  if (axis < 0 || axis > 2) throw std::invalid_argument("surface wall: periodic axis must be 0, 1 or 2");
  if (!(period_m > 0.0)) throw std::invalid_argument("surface wall: periodic length must be > 0");
  Vec3 shift = Vec3::Zero();
  shift[axis] = period_m;
  return find_periodic_companions(shift, tolerance_m);
}

int SurfaceWall::find_periodic_companions(const Vec3& shift, double tolerance_m) {
  if (!(shift.norm() > 0.0) || !shift.allFinite())
    throw std::invalid_argument("surface wall: periodic shift must be finite and non-zero");
  if (!(tolerance_m > 0.0)) throw std::invalid_argument("surface wall: companion tolerance must be > 0");
  std::vector<std::pair<int, int>> pairs = pairs_;
  const auto found = translate_pairs(mesh_.vertices(), shift, tolerance_m);
  pairs.insert(pairs.end(), found.begin(), found.end());
  const int added = static_cast<int>(found.size());
  set_periodic_companions(pairs);
  return added;
}

// ------------------------------------------------------------------------------------------------
// contacts and wear

void SurfaceWall::touches_after(const Vec3& x, double r, int64_t previous, std::vector<WallTouch>& out) const {
  const size_t first = out.size();
  mesh_.touches(pose_.to_body(x), r, previous, out);
  for (size_t k = first; k < out.size(); ++k) {
    out[k].point = pose_.to_world(out[k].point);
    out[k].normal = pose_.dir_to_world(out[k].normal);
  }
}

void SurfaceWall::add_pending(int v, const Vec3& d) {
  pending_[v] += d;
  if (!touched_flag_[v]) {
    touched_flag_[v] = 1;
    touched_.push_back(v);
  }
}

void SurfaceWall::deposit(const WallContactRecord& c, double debris_m3) {
  if (!(debris_m3 > 0.0)) {
    if (debris_m3 == 0.0) return;
    throw std::invalid_argument("surface wall: debris volume must be finite and >= 0, got " + std::to_string(debris_m3));
  }
  if (c.feature < 0 || c.feature >= static_cast<int64_t>(triangles_.size()))
    throw std::out_of_range("surface wall: contact names triangle " + std::to_string(c.feature) + " of " +
                            std::to_string(triangles_.size()));
  const int t = static_cast<int>(c.feature);
  const Vec3i& tri = triangles_[t];
  const TriangleCorners& g = mesh_.corners(t);  // the record the contact query read: in cache
  const Vec3 w = closest_point_weights(c.point_body, g.a, g.b, g.c);
  // Debris times the inward normal (thesis Listing 5.8: getNormal() * -Q), shared by weight.
  const Vec3 debris = -debris_m3 * c.normal_body;
  for (int k = 0; k < 3; ++k)
    if (w[k] != 0.0) add_pending(tri[k], w[k] * debris);
  if (recording_)
    for (int k = 0; k < 3; ++k) {
      field_.volume_m3[tri[k]] += w[k] * debris_m3;
      field_.vector_m3[tri[k]] += w[k] * debris;
    }
  triangle_debris_[t] += debris_m3;
  stats_.debris_received_m3 += debris_m3;
  stats_.debris_pending_m3 += debris_m3;
}

void SurfaceWall::end_step(double t, int64_t step) {
  if (++steps_since_update_ < params_.update_interval_steps) return;
  steps_since_update_ = 0;
  update(t, step);
}

void SurfaceWall::update(double t, int64_t step) {
  if (touched_.empty()) return;
  const double target = stats_.debris_pending_m3;

  // The moved set: touched vertices and their companions, unique, ascending for a solver that
  // needs it (the thesis's loop order).
  std::vector<int>& moved = moved_;
  std::vector<int>& groups = moved_groups_;
  moved.assign(touched_.begin(), touched_.end());
  groups.clear();
  for (int v : touched_)
    if (group_of_[v] >= 0) groups.push_back(group_of_[v]);
  std::sort(groups.begin(), groups.end());
  groups.erase(std::unique(groups.begin(), groups.end()), groups.end());
  for (int g : groups) moved.insert(moved.end(), groups_[g].begin(), groups_[g].end());
  // touched_ holds each vertex once; only companions can repeat one.
  if (!groups.empty() || solver_->moved_ascending()) sort_unique(moved, vertex_mark_);
  // The triangles around the moved set, once per update: for the mesh's update of their records
  // and, ascending, for a solver that sums over them (the exact solver's cubic is summed in that
  // order; the thesis solver sums over its own tetrahedra).
  incident_triangles(adjacency_, moved, triangle_mark_, incident_, solver_->uses_incident_triangles());

  for (int v : moved) scratch_[v] = pending_[v];
  // Companions: every member gets the group's summed displacement, once per update (Listing D.4;
  // for a pair a < b this is d_a + d_b for both, bit for bit what the thesis computes).
  for (int g : groups) {
    Vec3 sum = Vec3::Zero();
    for (int v : groups_[g]) sum += pending_[v];
    for (int v : groups_[g]) scratch_[v] = sum;
  }

  const SweptMesh sm{mesh_.vertices(), triangles_, adjacency_, connectivity_id_, &mesh_};
  last_report_ = solver_->solve(sm, moved, incident_, scratch_, target);
  const SolveReport& rep = last_report_;

  // Positions are original + accumulated offset: the offset sums small moves with rounding
  // relative to itself (not to the ~1 m coordinates), and the position is rounded once, so
  // rounding does not accumulate over millions of updates. One batched move re-indexes each
  // affected triangle once.
  std::vector<int>& ids = move_ids_;
  std::vector<Vec3>& to = move_to_;
  ids.clear();
  to.clear();
  constexpr size_t ahead = 4;  // the moved vertices are scattered: their rows are rarely in cache
  for (size_t k = 0; k < moved.size(); ++k) {
    if (k + ahead < moved.size()) {
      __builtin_prefetch(&offset_[moved[k + ahead]]);
      __builtin_prefetch(&original_[moved[k + ahead]]);
    }
    const int v = moved[k];
    if (scratch_[v] != Vec3::Zero()) {
      offset_[v] += scratch_[v];
      ids.push_back(v);
      to.push_back(original_[v] + offset_[v]);
    }
    scratch_[v] = Vec3::Zero();
  }
  if (!ids.empty()) mesh_.move_vertices(ids, to, &incident_);
  for (int v : touched_) {
    pending_[v] = Vec3::Zero();
    touched_flag_[v] = 0;
  }
  touched_.clear();

  const double err = rep.relative_error();
  stats_.debris_pending_m3 = 0.0;
  stats_.target_applied_m3 += target;
  stats_.swept_applied_m3 += rep.swept_signed_m3;
  stats_.abs_error_m3 += std::abs(rep.swept_signed_m3 - target);
  stats_.last_relative_error = err;
  stats_.max_relative_error = std::max(stats_.max_relative_error, err);
  ++stats_.updates;
  stats_.evaluations += rep.evaluations;
  stats_.rescalings += rep.rescalings;
  stats_.triangles_visited_last = rep.triangles_visited;
  stats_.triangles_visited += rep.triangles_visited;
  stats_.vertices_moved_last = static_cast<int64_t>(moved.size());
  if (static_cast<size_t>(rep.evaluations) >= eval_hist_.size()) eval_hist_.resize(rep.evaluations + 1, 0);
  ++eval_hist_[rep.evaluations];
  if (rep.failed()) {
    ++stats_.solver_failures;
    failures_.push_back({t, step, rep.evaluations, err, static_cast<int>(rep.status)});
  }
}

// ------------------------------------------------------------------------------------------------
// output

void SurfaceWall::surface(std::vector<Vec3>& vertices, std::vector<Eigen::Vector3i>& triangles) const {
  vertices.clear();
  vertices.reserve(mesh_.vertex_count());
  for (const Vec3& x : mesh_.vertices()) vertices.push_back(pose_.to_world(x));
  triangles = triangles_;
}

std::vector<double> SurfaceWall::vertex_depth_m() const {
  std::vector<double> d(original_.size());
  for (size_t v = 0; v < original_.size(); ++v) d[v] = -offset_[v].dot(vertex_normal0_[v]);
  return d;
}

double SurfaceWall::removed_volume_m3() const {
  std::vector<int> all(triangles_.size());
  std::iota(all.begin(), all.end(), 0);
  return swept_volume_signed(original_, triangles_, offset_, all);
}

int64_t SurfaceWall::turned_over_triangles() const {
  const std::vector<Vec3>& x = mesh_.vertices();
  int64_t turned = 0;
  for (const Vec3i& t : triangles_) {
    const Vec3 a0 = original_[t[0]], b0 = original_[t[1]], c0 = original_[t[2]];
    const Vec3 n0 = (b0 - a0).cross(c0 - a0);
    const Vec3 n = (x[t[1]] - x[t[0]]).cross(x[t[2]] - x[t[0]]);
    if (n.squaredNorm() > 0 && n0.squaredNorm() > 0 && n.dot(n0) <= 0) ++turned;
  }
  return turned;
}

std::vector<WallField> SurfaceWall::surface_fields() const {
  const std::vector<double> vd = vertex_depth_m();
  WallField debris{"debris_m3", triangle_debris_};
  WallField depth{"depth_m", std::vector<double>(triangles_.size())};
  for (size_t t = 0; t < triangles_.size(); ++t)
    depth.values[t] = (vd[triangles_[t][0]] + vd[triangles_[t][1]] + vd[triangles_[t][2]]) / 3.0;
  return {std::move(debris), std::move(depth)};
}

// ------------------------------------------------------------------------------------------------
// checkpoint

static_assert(sizeof(SurfaceWallStats) == 15 * 8, "SurfaceWallStats is written as raw bytes: keep it padding-free");

void SurfaceWall::save_state(StateWriter& w) const {
  w.tag("surface_wall");
  w.put<uint64_t>(original_.size());
  w.put<uint64_t>(triangles_.size());
  w.put<uint64_t>(pairs_.size());
  w.put_vector(offset_);
  w.put_vector(touched_);  // in touch order: the order of later updates' moved set does not depend
  std::vector<Vec3> pend;  // on it, but keeping it makes the resumed state identical
  pend.reserve(touched_.size());
  for (int v : touched_) pend.push_back(pending_[v]);
  w.put_vector(pend);
  w.put_vector(triangle_debris_);
  w.put<int32_t>(steps_since_update_);
  w.put(stats_);  // doubles and int64s only: no padding bytes
  w.put<uint64_t>(failures_.size());
  for (const auto& f : failures_) {  // field by field: the struct has padding
    w.put(f.time_s), w.put(f.step), w.put<int32_t>(f.evaluations), w.put(f.relative_error);
    w.put<int32_t>(f.status);
  }
  w.put_vector(eval_hist_);
  const SolveReport& p = last_report_;
  w.put<int32_t>(static_cast<int32_t>(p.status)), w.put<int32_t>(p.evaluations), w.put<int32_t>(p.rescalings);
  w.put(p.scale), w.put(p.target_m3), w.put(p.matched_m3), w.put(p.swept_signed_m3), w.put(p.triangles_visited);
}

void SurfaceWall::load_state(StateReader& r) {
  r.expect_tag("surface_wall");
  const auto nv = r.get<uint64_t>(), nt = r.get<uint64_t>(), np = r.get<uint64_t>();
  if (nv != original_.size() || nt != triangles_.size() || np != pairs_.size())
    throw std::runtime_error("checkpoint does not match the scene: surface wall with " + std::to_string(nv) +
                             " vertices, " + std::to_string(nt) + " triangles, " + std::to_string(np) +
                             " companion pairs; the scene has " + std::to_string(original_.size()) + ", " +
                             std::to_string(triangles_.size()) + ", " + std::to_string(pairs_.size()));
  r.get_vector(offset_);
  if (offset_.size() != nv) throw std::runtime_error("checkpoint is corrupt: surface wall vertex count");
  std::vector<int> ids;
  std::vector<Vec3> to;
  for (int v = 0; v < static_cast<int>(nv); ++v) {
    const Vec3 x = original_[v] + offset_[v];
    if (std::memcmp(x.data(), mesh_.vertex(v).data(), sizeof(Vec3)) != 0) ids.push_back(v), to.push_back(x);
  }
  if (!ids.empty()) mesh_.move_vertices(ids, to);
  for (int v : touched_) pending_[v] = Vec3::Zero(), touched_flag_[v] = 0;
  std::vector<int> touched;
  std::vector<Vec3> pend;
  r.get_vector(touched);
  r.get_vector(pend);
  if (pend.size() != touched.size()) throw std::runtime_error("checkpoint is corrupt: surface wall pending debris");
  touched_.clear();
  for (size_t k = 0; k < touched.size(); ++k) {
    const int v = touched[k];
    if (v < 0 || v >= static_cast<int>(nv) || touched_flag_[v])
      throw std::runtime_error("checkpoint is corrupt: surface wall pending vertex");
    touched_flag_[v] = 1;
    touched_.push_back(v);
    pending_[v] = pend[k];
  }
  r.get_vector(triangle_debris_);
  if (triangle_debris_.size() != nt) throw std::runtime_error("checkpoint is corrupt: surface wall debris");
  steps_since_update_ = r.get<int32_t>();
  stats_ = r.get<SurfaceWallStats>();
  const auto nf = r.get<uint64_t>();
  failures_.clear();
  for (uint64_t k = 0; k < nf; ++k) {
    SurfaceWallFailure f;
    f.time_s = r.get<double>(), f.step = r.get<int64_t>(), f.evaluations = r.get<int32_t>();
    f.relative_error = r.get<double>(), f.status = r.get<int32_t>();
    failures_.push_back(f);
  }
  r.get_vector(eval_hist_);
  SolveReport& p = last_report_;
  p.status = static_cast<SolveStatus>(r.get<int32_t>());
  p.evaluations = r.get<int32_t>(), p.rescalings = r.get<int32_t>();
  p.scale = r.get<double>(), p.target_m3 = r.get<double>(), p.matched_m3 = r.get<double>();
  p.swept_signed_m3 = r.get<double>(), p.triangles_visited = r.get<int64_t>();
}

}  // namespace tw
