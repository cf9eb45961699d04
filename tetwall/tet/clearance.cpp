// Clearance bounds (clearance.h). Each bound is the gap between the two point sets' projections on
// one direction, which never exceeds their distance: the direction is that of the closest points
// (computed in plain doubles, which only makes it a worse direction, never a wrong bound) or an
// axis of the separating-axis test. Rounding of the projections is paid by a margin of 1e-10 of the
// sets' extent, far above the error of these few products.
#include "clearance.h"

#include <algorithm>
#include <cmath>

#include "core/triangle_geometry.h"
#include "validity_checks.h"

namespace tw {

namespace {

// Largest gap between the projections of A[0..na) and B[0..nb) on u, less the rounding margin.
double gap_along(const Vec3& u, const Vec3* A, int na, const Vec3* B, int nb) {
  const double len = u.norm();
  if (!(len > 0.0)) return 0.0;
  const Vec3 o = A[0];
  double alo = 0.0, ahi = 0.0, blo = (B[0] - o).dot(u), bhi = blo, extent = 0.0;
  for (int i = 0; i < na; ++i) {
    const Vec3 a = A[i] - o;
    const double pa = a.dot(u);
    alo = std::min(alo, pa);
    ahi = std::max(ahi, pa);
    extent = std::max(extent, a.cwiseAbs().maxCoeff());
  }
  for (int i = 0; i < nb; ++i) {
    const Vec3 b = B[i] - o;
    const double pb = b.dot(u);
    blo = std::min(blo, pb);
    bhi = std::max(bhi, pb);
    extent = std::max(extent, b.cwiseAbs().maxCoeff());
  }
  return std::max(0.0, std::max(blo - ahi, alo - bhi) / len - 1e-10 * extent);
}

// Closest points of segments p1q1 and p2q2 (Ericson 2005, Real-Time Collision Detection, 5.1.9).
void closest_between_segments(const Vec3& p1, const Vec3& q1, const Vec3& p2, const Vec3& q2, Vec3& c1, Vec3& c2) {
  const Vec3 d1 = q1 - p1, d2 = q2 - p2, r = p1 - p2;
  const double a = d1.squaredNorm(), e = d2.squaredNorm(), f = d2.dot(r);
  double s = 0.0, t = 0.0;
  if (a > 0.0 || e > 0.0) {
    if (!(a > 0.0)) {
      t = std::clamp(f / e, 0.0, 1.0);
    } else {
      const double c = d1.dot(r);
      if (!(e > 0.0)) {
        s = std::clamp(-c / a, 0.0, 1.0);
      } else {
        const double b = d1.dot(d2), denom = a * e - b * b;
        s = denom > 0.0 ? std::clamp((b * f - c * e) / denom, 0.0, 1.0) : 0.0;
        t = (b * s + f) / e;
        if (t < 0.0) {
          t = 0.0;
          s = std::clamp(-c / a, 0.0, 1.0);
        } else if (t > 1.0) {
          t = 1.0;
          s = std::clamp((b - c) / a, 0.0, 1.0);
        }
      }
    }
  }
  c1 = p1 + s * d1;
  c2 = p2 + t * d2;
}

double point_triangle_bound(const Vec3& x, const Vec3 T[3]) {
  const Vec3 n = (T[1] - T[0]).cross(T[2] - T[0]);
  if (!(n.squaredNorm() > 0.0)) return 0.0;
  const Vec3 c = closest_on_triangle(x, T[0], T[1], T[2]).point;
  return std::max(gap_along(x - c, &x, 1, T, 3), gap_along(n, &x, 1, T, 3));
}

double segment_segment_bound(const Vec3& p1, const Vec3& q1, const Vec3& p2, const Vec3& q2) {
  Vec3 c1, c2;
  closest_between_segments(p1, q1, p2, q2, c1, c2);
  const Vec3 A[2] = {p1, q1}, B[2] = {p2, q2};
  return gap_along(c2 - c1, A, 2, B, 2);
}

// Segment ab and triangle T: the direction of the closest of the candidate pairs (ends against the
// triangle, the segment against its edges), or the triangle's normal.
double segment_triangle_bound(const Vec3& a, const Vec3& b, const Vec3 T[3]) {
  const Vec3 n = (T[1] - T[0]).cross(T[2] - T[0]);
  if (!(n.squaredNorm() > 0.0)) return 0.0;
  Vec3 best = a - closest_on_triangle(a, T[0], T[1], T[2]).point;
  const Vec3 fromb = b - closest_on_triangle(b, T[0], T[1], T[2]).point;
  if (fromb.squaredNorm() < best.squaredNorm()) best = fromb;
  for (int k = 0; k < 3; ++k) {
    Vec3 c1, c2;
    closest_between_segments(a, b, T[k], T[(k + 1) % 3], c1, c2);
    if ((c1 - c2).squaredNorm() < best.squaredNorm()) best = c1 - c2;
  }
  const Vec3 S[2] = {a, b};
  return std::max(gap_along(best, S, 2, T, 3), gap_along(n, S, 2, T, 3));
}

}  // namespace

// The separating-axis candidates: the two normals, each triangle's in-plane edge normals, the
// coordinate axes; any unit direction's gap bounds the distance from below.
double separation_lower_bound(const Vec3 A[3], const Vec3 B[3]) {
  const Vec3 o = A[0];
  Vec3 a[3], b[3];
  double extent = 0.0;
  for (int i = 0; i < 3; ++i) {
    a[i] = A[i] - o;
    b[i] = B[i] - o;
    extent = std::max({extent, a[i].cwiseAbs().maxCoeff(), b[i].cwiseAbs().maxCoeff()});
  }
  double best = 0.0;
  auto axis = [&](const Vec3& u) {
    const double len = u.norm();
    if (!(len > 0.0)) return;
    double alo = a[0].dot(u), ahi = alo, blo = b[0].dot(u), bhi = blo;
    for (int i = 1; i < 3; ++i) {
      const double pa = a[i].dot(u), pb = b[i].dot(u);
      alo = std::min(alo, pa);
      ahi = std::max(ahi, pa);
      blo = std::min(blo, pb);
      bhi = std::max(bhi, pb);
    }
    best = std::max(best, std::max(blo - ahi, alo - bhi) / len);
  };
  const Vec3 na = (a[1] - a[0]).cross(a[2] - a[0]), nb = (b[1] - b[0]).cross(b[2] - b[0]);
  axis(na);
  axis(nb);
  for (int k = 0; k < 3; ++k) {
    axis((a[(k + 1) % 3] - a[k]).cross(na));
    axis((b[(k + 1) % 3] - b[k]).cross(nb));
    axis(Vec3::Unit(k));
  }
  return std::max(0.0, best - 1e-10 * extent);
}

double corner_clearance(const std::vector<Vec3>& pts, const Vec3i& h, const Vec3i& g) {
  int hs[3], gs[3];
  const int n_shared = shared_corners(h, g, hs, gs);
  const Vec3 H[3] = {pts[h[0]], pts[h[1]], pts[h[2]]}, G[3] = {pts[g[0]], pts[g[1]], pts[g[2]]};
  if (n_shared == 0) return separation_lower_bound(H, G);
  if (n_shared >= 3) return 0.0;
  if (n_shared == 2) {
    const Vec3 p = H[hs[0]], q = H[hs[1]], r = H[3 - hs[0] - hs[1]], s = G[3 - gs[0] - gs[1]];
    const Vec3 pqr[3] = {p, q, r}, pqs[3] = {p, q, s};
    return std::min({point_triangle_bound(s, pqr), point_triangle_bound(r, pqs), segment_segment_bound(p, s, q, r),
                     segment_segment_bound(q, s, p, r)});
  }
  const int i = hs[0], j = gs[0];
  return std::min(segment_triangle_bound(G[(j + 1) % 3], G[(j + 2) % 3], H),
                  segment_triangle_bound(H[(i + 1) % 3], H[(i + 2) % 3], G));
}

}  // namespace tw
