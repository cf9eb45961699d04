#include "half_space_wall.h"

#include <cmath>
#include <limits>
#include <stdexcept>

namespace tw {

HalfSpaceWall::HalfSpaceWall(std::vector<HalfSpace> faces) : faces_(std::move(faces)) {
  if (faces_.empty()) throw std::invalid_argument("half_spaces: expected at least one face");
  for (auto& f : faces_) {
    const double len = f.normal.norm();
    if (!(len > 0) || !std::isfinite(len)) throw std::invalid_argument("half_spaces: face normal must be non-zero");
    f.normal /= len;
    f.offset /= len;
  }
}

namespace {

constexpr double kInsideTol = 1e-12;  // m: a candidate point may violate another face by this much

bool inside_all(const std::vector<HalfSpace>& faces, const Vec3& y, size_t skip_a, size_t skip_b,
                size_t skip_c) {
  for (size_t k = 0; k < faces.size(); ++k) {
    if (k == skip_a || k == skip_b || k == skip_c) continue;
    if (faces[k].normal.dot(y) - faces[k].offset > kInsideTol) return false;
  }
  return true;
}

}  // namespace

bool HalfSpaceWall::may_reach(const Vec3& x_world, double reach) const {
  // The distance to a convex solid is at least its largest signed face-plane distance.
  const Vec3 x = pose_is_identity() ? x_world : pose_.to_body(x_world);
  for (const HalfSpace& f : faces_)
    if (f.normal.dot(x) - f.offset >= reach) return false;
  return true;
}

void HalfSpaceWall::touches_after(const Vec3& x_world, double r, int64_t, std::vector<WallTouch>& out) const {
  if (faces_.size() == 1 && pose_is_identity()) {
    // The common case, a fixed plane: one signed distance.
    const HalfSpace& f = faces_[0];
    const double d = f.normal.dot(x_world) - f.offset;
    if (d >= r) return;
    out.push_back({x_world - d * f.normal, f.normal, r - d, 0});
    return;
  }
  const Vec3 x = pose_.to_body(x_world);
  constexpr size_t none = std::numeric_limits<size_t>::max();
  // Signed distances to each face plane (positive outside the solid).
  double dmax = -std::numeric_limits<double>::infinity();
  size_t kmax = 0;
  for (size_t k = 0; k < faces_.size(); ++k) {
    const double d = faces_[k].normal.dot(x) - faces_[k].offset;
    if (d > dmax) { dmax = d; kmax = k; }
  }
  if (dmax >= r) return;  // farther than r from at least one supporting plane: no contact

  Vec3 closest = x;
  Vec3 normal = Vec3::UnitZ();
  double dist;
  if (dmax <= 0.0) {
    // Centre inside the solid: push out through the nearest face.
    closest = x - dmax * faces_[kmax].normal;
    normal = faces_[kmax].normal;
    dist = dmax;  // negative: overlap exceeds the radius
  } else {
    // Closest point of a convex polyhedron: the best valid projection onto a face, an edge line or
    // a vertex (for the few faces such walls have, enumeration is exact and cheap).
    double best = std::numeric_limits<double>::infinity();
    auto consider = [&](const Vec3& y) {
      const double d2 = (x - y).squaredNorm();
      if (d2 < best) { best = d2; closest = y; }
    };
    const size_t n = faces_.size();
    for (size_t a = 0; a < n; ++a) {
      const double d = faces_[a].normal.dot(x) - faces_[a].offset;
      if (d <= 0) continue;
      const Vec3 y = x - d * faces_[a].normal;
      if (inside_all(faces_, y, a, none, none)) consider(y);
    }
    for (size_t a = 0; a < n && n > 1; ++a)
      for (size_t b = a + 1; b < n; ++b) {
        const Vec3 na = faces_[a].normal, nb = faces_[b].normal;
        const Vec3 dir = na.cross(nb);
        const double dd = dir.squaredNorm();
        if (dd < 1e-20) continue;  // parallel planes do not meet
        // A point on both planes: p0 = (ca (nb x d) + cb (d x na)) / |d|^2 with d = na x nb;
        // then the point of that line nearest to x.
        const Vec3 p0 = (faces_[a].offset * nb.cross(dir) + faces_[b].offset * dir.cross(na)) / dd;
        const Vec3 dirn = dir / std::sqrt(dd);
        const Vec3 y = p0 + dirn * dirn.dot(x - p0);
        if (inside_all(faces_, y, a, b, none)) consider(y);
      }
    for (size_t a = 0; a < n && n > 2; ++a)
      for (size_t b = a + 1; b < n; ++b)
        for (size_t c = b + 1; c < n; ++c) {
          Mat3 m;
          m.row(0) = faces_[a].normal;
          m.row(1) = faces_[b].normal;
          m.row(2) = faces_[c].normal;
          if (std::abs(m.determinant()) < 1e-12) continue;
          const Vec3 y = m.partialPivLu().solve(Vec3(faces_[a].offset, faces_[b].offset, faces_[c].offset));
          if (inside_all(faces_, y, a, b, c)) consider(y);
        }
    if (!std::isfinite(best)) return;
    dist = std::sqrt(best);
    if (dist >= r) return;
    normal = (x - closest) / dist;
  }
  WallTouch t;
  t.point = pose_.to_world(closest);
  t.normal = pose_.dir_to_world(normal);
  t.overlap = r - dist;
  t.feature = static_cast<int64_t>(kmax);
  out.push_back(t);
}

namespace {
// Sutherland-Hodgman: keeps the part of a convex polygon with n . x <= c.
std::vector<Vec3> clip(const std::vector<Vec3>& poly, const Vec3& n, double c) {
  std::vector<Vec3> out;
  for (size_t i = 0; i < poly.size(); ++i) {
    const Vec3& a = poly[i];
    const Vec3& b = poly[(i + 1) % poly.size()];
    const double da = n.dot(a) - c, db = n.dot(b) - c;
    if (da <= 0) out.push_back(a);
    if ((da < 0 && db > 0) || (da > 0 && db < 0)) out.push_back(a + (b - a) * (da / (da - db)));
  }
  return out;
}
}  // namespace

void HalfSpaceWall::surface(std::vector<Vec3>& vertices, std::vector<Eigen::Vector3i>& triangles) const {
  vertices.clear();
  triangles.clear();
  const double span = 2.0 * (box_hi_ - box_lo_).norm() + 1.0;
  const Vec3 mid = 0.5 * (box_lo_ + box_hi_);
  for (size_t k = 0; k < faces_.size(); ++k) {
    const Vec3 n = faces_[k].normal;
    const Vec3 o = mid - (n.dot(mid) - faces_[k].offset) * n;  // point on the plane near the box
    Vec3 u = n.unitOrthogonal(), v = n.cross(u);
    std::vector<Vec3> poly = {o + span * (u + v), o + span * (-u + v), o + span * (-u - v), o + span * (u - v)};
    for (int a = 0; a < 3; ++a) {
      poly = clip(poly, Vec3::Unit(a), box_hi_[a]);
      poly = clip(poly, -Vec3::Unit(a), -box_lo_[a]);
    }
    for (size_t j = 0; j < faces_.size(); ++j)
      if (j != k) poly = clip(poly, faces_[j].normal, faces_[j].offset);
    if (poly.size() < 3) continue;
    const int base = static_cast<int>(vertices.size());
    for (auto& p : poly) vertices.push_back(pose_.to_world(p));
    for (size_t i = 1; i + 1 < poly.size(); ++i)
      triangles.emplace_back(base, base + static_cast<int>(i), base + static_cast<int>(i) + 1);
  }
}

}  // namespace tw
