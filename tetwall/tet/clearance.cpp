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
  double extent = 0.0;
  auto span = [&](const Vec3* P, int n, double& lo, double& hi) {
    lo = hi = (P[0] - o).dot(u);
    for (int i = 0; i < n; ++i) {
      const Vec3 x = P[i] - o;
      const double px = x.dot(u);
      lo = std::min(lo, px);
      hi = std::max(hi, px);
      extent = std::max(extent, x.cwiseAbs().maxCoeff());
    }
  };
  double alo, ahi, blo, bhi;
  span(A, na, alo, ahi);
  span(B, nb, blo, bhi);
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
  const Vec3 na = (A[1] - A[0]).cross(A[2] - A[0]), nb = (B[1] - B[0]).cross(B[2] - B[0]);
  double best = std::max(gap_along(na, A, 3, B, 3), gap_along(nb, A, 3, B, 3));
  for (int k = 0; k < 3; ++k) {
    best = std::max(best, gap_along((A[(k + 1) % 3] - A[k]).cross(na), A, 3, B, 3));
    best = std::max(best, gap_along((B[(k + 1) % 3] - B[k]).cross(nb), A, 3, B, 3));
    best = std::max(best, gap_along(Vec3::Unit(k), A, 3, B, 3));
  }
  return best;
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
