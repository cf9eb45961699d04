// Joined periodic ends of the tetrahedral wall: a wall meshed as one period of a periodic solid
// (an axial slice of a mill liner, its end faces meshed alike) made to wear and touch as that solid.
//
// Three things cross the seam, nothing else:
//  - exposure: an end face is part of the contact surface only while the tet across the seam is
//    gone, so an intact seam is no wall and a pit that reaches it has a side there;
//  - carry (removal cascade, extrapolated debris): across an end face to the tet across the seam;
//  - contact: a sphere within reach of one end also queries the mesh's images at +-shift.
// Topology (holes, components, fragments) is counted on the mesh as cut: gluing it would add the
// period's own loops to b1.
//
// One contact per patch across the seam. The mesh gives one contact per patch within itself (an
// edge point is a minimum only if every other triangle on that edge has its closest point there);
// a seam edge has its other triangles in the neighbouring copy, which the mesh cannot see. So a
// contact whose closest point lies on the seam, on a triangle that is not itself an end face, is
// dropped when a triangle of the neighbouring copy around that point is closer to the sphere (the
// glued surface goes on past the seam there, and that copy reports the real minimum); kept once
// when both copies find the same seam point (a crease along the seam). Two face contacts on either
// side of the seam whose normals differ by less than the patch angle are one patch (the deeper
// stays), as within the mesh.
#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include "core/boundaries.h"
#include "core/triangle_geometry.h"
#include "tet_wall.h"

namespace tw {

int TetWall::join_periodic_ends(const Vec3& shift, double tolerance) {
  if (joined_) throw std::logic_error("tet wall: periodic ends joined twice");
  if (params_.mode != TetWallMode::remove)
    throw std::invalid_argument("tet wall: periodic ends can be joined in removal mode only (collapse mode "
                                "moves an end's nodes without their images across the seam)");
  if (updates_ > 0 || removed_elements_ > 0)
    throw std::logic_error("tet wall: periodic ends must be joined before the first update");
  const auto pairs = periodic_face_pairs(shift, tolerance);
  mark_cut_pairs(pairs);
  if (pairs.empty()) return 0;
  const size_t slots = 4 * tets_.size();
  partner_.assign(slots, -1);
  seam_side_.assign(slots, 0);
  for (const auto& [a, b] : pairs) {
    partner_[a] = b, partner_[b] = a;
    seam_side_[a] = -1, seam_side_[b] = +1;   // a's nodes + shift are b's: a is at the low end
  }
  node_up_.assign(nodes_.size(), -1);
  node_down_.assign(nodes_.size(), -1);
  for (const auto& [a, b] : translate_pairs(nodes0_, shift, tolerance)) node_up_[a] = b, node_down_[b] = a;
  shift_ = shift;
  axis_ = shift / shift.norm();
  // The low end's plane: the mean position of its faces' nodes along the axis.
  double sum = 0.0;
  int count = 0;
  for (const auto& [a, b] : pairs)
    for (int v : tet_face(tets_[a / 4], a % 4)) sum += nodes0_[v].dot(axis_), ++count;
  seam_lo_ = sum / count;
  seam_hi_ = seam_lo_ + shift.norm();
  seam_tolerance_ = tolerance;
  // An intact seam is no surface: the paired faces leave the contact surface.
  for (const auto& [a, b] : pairs)
    for (int slot : {a, b}) {
      const int id = face_tri_[slot];
      if (id < 0) continue;
      mesh_.remove_triangle(id);
      tri_face_[id] = -1;
      face_tri_[slot] = -1;
    }
  joined_ = true;
  return static_cast<int>(2 * pairs.size());
}

TetWall::Across TetWall::across(int t, int k) const {
  const int nb = adj_[t][k];
  if (nb >= 0) return {nb, face_towards(nb, t), Vec3::Zero()};
  if (!joined_) return {};
  const int p = partner_[4 * t + k];
  if (p < 0) return {};
  // t at the low end: the tet across lies one shift below, i.e. its coordinates - shift.
  return {p / 4, p % 4, static_cast<double>(seam_side_[4 * t + k]) * shift_};
}

Vec3 TetWall::into_period(Vec3 p) const {
  const double d = p.dot(axis_);
  if (d < seam_lo_ - seam_tolerance_) p += shift_;
  else if (d > seam_hi_ + seam_tolerance_) p -= shift_;
  return p;
}

bool TetWall::seam_point_is_covered(const WallTouch& c, int copy, const Vec3& x) const {
  // c (body frame, next to x) was found in copy `copy` (the mesh + copy * shift). Which end plane
  // is it on, and is its triangle an end face (exposed because the tet across is gone: real)?
  const int slot = tri_face_[c.feature];
  if (partner_[slot] >= 0) return false;
  const double d = c.point.dot(axis_);
  int other;   // the neighbouring copy across that plane
  if (std::abs(d - (seam_lo_ + copy * (seam_hi_ - seam_lo_))) <= seam_tolerance_) other = copy - 1;
  else if (std::abs(d - (seam_hi_ + copy * (seam_hi_ - seam_lo_))) <= seam_tolerance_) other = copy + 1;
  else return false;   // not on the seam
  // The corners of c's triangle on the seam carry the point (an edge or a corner of it).
  const Vec3 xm = x - static_cast<double>(copy) * shift_;   // x in c's copy's mesh coordinates
  const Vec3i& tri = mesh_.triangle(static_cast<int>(c.feature));
  const ClosestOnTriangle on = closest_on_triangle(xm, mesh_.vertex(tri[0]), mesh_.vertex(tri[1]), mesh_.vertex(tri[2]));
  int seam_nodes[2], n = 0;
  if (is_edge(on.feature)) {
    const int i = feature_index(on.feature);
    seam_nodes[n++] = tri[i];
    seam_nodes[n++] = tri[(i + 1) % 3];
  } else if (is_vertex(on.feature)) {
    seam_nodes[n++] = tri[feature_index(on.feature)];
  } else {
    return false;   // a face point on the plane: a face lying in it, real
  }
  // Their images in the other copy's mesh coordinates.
  const std::vector<int>& step = other < copy ? node_up_ : node_down_;
  for (int i = 0; i < n; ++i) {
    seam_nodes[i] = step[seam_nodes[i]];
    if (seam_nodes[i] < 0) return false;   // no image: the seam is an edge of the wall there
  }
  const Vec3 xo = x - static_cast<double>(other) * shift_;
  const double mine = (c.point - x).squaredNorm();
  for (int t : mesh_.triangles_at(seam_nodes[0])) {
    const Vec3i& u = mesh_.triangle(t);
    if (n == 2 && u[0] != seam_nodes[1] && u[1] != seam_nodes[1] && u[2] != seam_nodes[1]) continue;
    const Vec3 a = mesh_.vertex(u[0]), b = mesh_.vertex(u[1]), e = mesh_.vertex(u[2]);
    if (!(triangle_area_vector(a, b, e).squaredNorm() > 0.0)) continue;
    const double theirs = (closest_on_triangle(xo, a, b, e).point - xo).squaredNorm();
    if (theirs < mine * (1.0 - 1e-12)) return true;   // the glued surface is closer past the seam
  }
  return false;
}

void TetWall::add_image_touches(const Vec3& x, double r, size_t first, std::vector<WallTouch>& out) const {
  const size_t direct_end = out.size();
  // copy[i] of contact first + i: 0 direct, -1 the mesh - shift (found from x + shift), +1.
  int8_t copies[64];
  size_t n = direct_end - first;
  if (n > 64) return;   // never on a wall: a sphere touching more than 64 patches
  std::fill(copies, copies + n, 0);
  for (const int copy : {-1, +1}) {
    const size_t before = out.size();
    const Vec3 offset = static_cast<double>(copy) * shift_;
    mesh_.touches(x - offset, r, out);
    for (size_t i = before; i < out.size() && n < 64; ++i, ++n) {
      out[i].point += offset;
      copies[n] = static_cast<int8_t>(copy);
    }
    out.resize(first + n);
  }
  if (out.size() == direct_end) return;   // nothing across the seam: the direct contacts stand
  uint8_t keep[64];
  std::fill(keep, keep + n, 1);
  for (size_t i = 0; i < n; ++i)
    if (seam_point_is_covered(out[first + i], copies[i], x)) keep[i] = 0;
  const double patch_cos = std::cos(mesh_.patch_angle());
  for (size_t i = 0; i < n; ++i)
    for (size_t j = i + 1; j < n && keep[i]; ++j) {
      if (!keep[j] || copies[i] == copies[j]) continue;
      const WallTouch &a = out[first + i], &b = out[first + j];
      const bool same_point = (a.point - b.point).squaredNorm() <= seam_tolerance_ * seam_tolerance_;
      if (!same_point && !(a.normal.dot(b.normal) > patch_cos)) continue;
      // One patch: the deeper stays (the first, the direct one, on a tie).
      if (b.overlap > a.overlap) keep[i] = 0;
      else keep[j] = 0;
    }
  size_t w = first;
  for (size_t i = 0; i < n; ++i)
    if (keep[i]) out[w++] = out[first + i];
  out.resize(w);
}

}  // namespace tw
