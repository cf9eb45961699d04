// The only CGAL translation unit of the tetrahedral wall (exact predicates, box intersection).
#include "validity_checks.h"

#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/box_intersection_d.h>

#include <algorithm>
#include <cmath>

namespace tw {

namespace {

using K = CGAL::Exact_predicates_inexact_constructions_kernel;
using Point = K::Point_3;
using Segment = K::Segment_3;
using Triangle = K::Triangle_3;

Point P(const Vec3& x) { return Point(x.x(), x.y(), x.z()); }

// Sign of det[b-a, c-a, d-a] in plain doubles when the rounding error cannot change it, else 0
// ("not sure": the caller asks CGAL). The bound is the determinant's permanent (the same sum with
// every term's absolute value) times 1e-13, over 400 times Shewchuk's static bound for orient3d
// ((7 + 56 eps) eps, J. R. Shewchuk 1997, "Adaptive precision floating-point arithmetic and fast
// robust geometric predicates", Discrete Comput. Geom. 18:305), which covers the rounding of the
// differences and of the products.
int fast_orientation(const Vec3& a, const Vec3& b, const Vec3& c, const Vec3& d) {
  const double bx = b.x() - a.x(), by = b.y() - a.y(), bz = b.z() - a.z();
  const double cx = c.x() - a.x(), cy = c.y() - a.y(), cz = c.z() - a.z();
  const double dx = d.x() - a.x(), dy = d.y() - a.y(), dz = d.z() - a.z();
  const double m1 = cy * dz - cz * dy, m2 = cz * dx - cx * dz, m3 = cx * dy - cy * dx;
  const double det = bx * m1 + by * m2 + bz * m3;
  const double perm = std::abs(bx) * (std::abs(cy * dz) + std::abs(cz * dy)) +
                      std::abs(by) * (std::abs(cz * dx) + std::abs(cx * dz)) +
                      std::abs(bz) * (std::abs(cx * dy) + std::abs(cy * dx));
  const double bound = 1e-13 * perm;
  if (det > bound) return 1;
  if (det < -bound) return -1;
  return 0;
}

// True when the points p[0..n) lie certainly strictly on one side of the plane (a, b, c).
bool certainly_one_side(const Vec3& a, const Vec3& b, const Vec3& c, const Vec3* p, int n) {
  const int s0 = fast_orientation(a, b, c, p[0]);
  if (s0 == 0) return false;
  for (int i = 1; i < n; ++i)
    if (fast_orientation(a, b, c, p[i]) != s0) return false;
  return true;
}

// Sign of ((q-p) x ((q-p) x (r-p))) . (x-p) when the rounding cannot change it, else 0. The plane
// through the line pq perpendicular to the triangle (p, q, r) has r strictly on its negative side
// (the value at r is -|n|^2) and p, q on it, so the triangle lies in its closed negative half.
// Coplanar neighbours on a flat surface defeat the plane-of-a-triangle filters above (every point
// lies on the other's plane), and CGAL's exact arithmetic then decided every pair; this plane
// separates them in plain doubles. The bound is the same permanent-based one as fast_orientation's
// (about 8 roundings along any path here, 1e-13 is over 50x their bound).
int side_of_edge_plane(const Vec3& p, const Vec3& q, const Vec3& r, const Vec3& x) {
  const Vec3 e = q - p, f = r - p, g = x - p;
  const Vec3 ea = e.cwiseAbs(), fa = f.cwiseAbs(), ga = g.cwiseAbs();
  const Vec3 n(e.y() * f.z() - e.z() * f.y(), e.z() * f.x() - e.x() * f.z(), e.x() * f.y() - e.y() * f.x());
  const Vec3 na(ea.y() * fa.z() + ea.z() * fa.y(), ea.z() * fa.x() + ea.x() * fa.z(), ea.x() * fa.y() + ea.y() * fa.x());
  const Vec3 w(e.y() * n.z() - e.z() * n.y(), e.z() * n.x() - e.x() * n.z(), e.x() * n.y() - e.y() * n.x());
  const Vec3 wa(ea.y() * na.z() + ea.z() * na.y(), ea.z() * na.x() + ea.x() * na.z(), ea.x() * na.y() + ea.y() * na.x());
  const double v = w.dot(g), bound = 1e-13 * wa.dot(ga);
  if (v > bound) return 1;
  if (v < -bound) return -1;
  return 0;
}

// True when the points x[0..n) lie certainly strictly on the positive side of the plane through
// p, q perpendicular to (p, q, r): then they are separated from that triangle (side_of_edge_plane).
bool beyond_edge(const Vec3& p, const Vec3& q, const Vec3& r, const Vec3* x, int n) {
  for (int i = 0; i < n; ++i)
    if (side_of_edge_plane(p, q, r, x[i]) != 1) return false;
  return true;
}

}  // namespace

int exact_tet_orientation(const Vec3& a, const Vec3& b, const Vec3& c, const Vec3& d) {
  if (const int s = fast_orientation(a, b, c, d)) return s;
  switch (CGAL::orientation(P(a), P(b), P(c), P(d))) {
    case CGAL::POSITIVE: return 1;
    case CGAL::NEGATIVE: return -1;
    default: return 0;
  }
}

bool triangles_intersect(const std::vector<Vec3>& pts, const Vec3i& h, const Vec3i& g) {
  // Shared vertices: positions in h and g.
  int hs[3], gs[3];
  const int n_shared = shared_corners(h, g, hs, gs);
  if (n_shared >= 3) return true;  // the same triangle twice
  // Filters in plain doubles (certain answers only; the exact tests below decide the rest).
  {
    const Vec3 H[3] = {pts[h[0]], pts[h[1]], pts[h[2]]}, G[3] = {pts[g[0]], pts[g[1]], pts[g[2]]};
    if (n_shared == 2) {
      // Not coplanar: no fold.
      const Vec3 p = H[hs[0]], q = H[hs[1]], r = H[3 - hs[0] - hs[1]], s = G[3 - gs[0] - gs[1]];
      if (fast_orientation(H[0], H[1], H[2], s) != 0) return false;
      // s beyond the shared edge, away from r: no fold whether coplanar or not.
      if (side_of_edge_plane(p, q, r, s) == 1) return false;
    } else if (n_shared == 1) {
      // Each triangle's opposite edge lies strictly on one side of the other's plane.
      const int i = hs[0], j = gs[0];
      const Vec3 eg[2] = {G[(j + 1) % 3], G[(j + 2) % 3]}, eh[2] = {H[(i + 1) % 3], H[(i + 2) % 3]};
      if (certainly_one_side(H[0], H[1], H[2], eg, 2) && certainly_one_side(G[0], G[1], G[2], eh, 2)) return false;
      // A plane through an edge at the shared vertex v, perpendicular to its triangle, with the other
      // triangle's two other corners strictly beyond: they meet in v only (the exact tests below
      // then find neither opposite edge touching the other triangle).
      const Vec3 v = H[i];
      if (beyond_edge(v, eh[0], eh[1], eg, 2) || beyond_edge(v, eh[1], eh[0], eg, 2) ||
          beyond_edge(v, eg[0], eg[1], eh, 2) || beyond_edge(v, eg[1], eg[0], eh, 2))
        return false;
    } else {
      // Separating plane: one triangle's plane has the other strictly on one side.
      if (certainly_one_side(H[0], H[1], H[2], G, 3) || certainly_one_side(G[0], G[1], G[2], H, 3)) return false;
      // Or a plane through one triangle's edge, perpendicular to it (coplanar triangles: the
      // separating axis of two disjoint convex polygons is an edge normal of one of them).
      for (int k = 0; k < 3; ++k) {
        if (beyond_edge(H[k], H[(k + 1) % 3], H[(k + 2) % 3], G, 3)) return false;
        if (beyond_edge(G[k], G[(k + 1) % 3], G[(k + 2) % 3], H, 3)) return false;
      }
    }
  }
  if (n_shared == 2) {
    // Shared edge (p, q), third vertices r (of h) and s (of g): they intersect only if they are
    // coplanar and s lies on r's side of the edge, i.e. the two triangles fold onto each other.
    const Point p = P(pts[h[hs[0]]]), q = P(pts[h[hs[1]]]);
    const Point r = P(pts[h[3 - hs[0] - hs[1]]]), s = P(pts[g[3 - gs[0] - gs[1]]]);
    return CGAL::coplanar(p, q, r, s) && CGAL::coplanar_orientation(p, q, r, s) == CGAL::POSITIVE;
  }
  const Triangle th(P(pts[h[0]]), P(pts[h[1]]), P(pts[h[2]]));
  const Triangle tg(P(pts[g[0]]), P(pts[g[1]]), P(pts[g[2]]));
  if (n_shared == 1) {
    // Shared vertex: a real intersection makes the edge opposite it in one triangle meet the other.
    const int i = hs[0], j = gs[0];
    const Segment sh(P(pts[h[(i + 1) % 3]]), P(pts[h[(i + 2) % 3]]));
    const Segment sg(P(pts[g[(j + 1) % 3]]), P(pts[g[(j + 2) % 3]]));
    return CGAL::do_intersect(th, sg) || CGAL::do_intersect(tg, sh);
  }
  return CGAL::do_intersect(th, tg);
}

int count_soup_intersections(const std::vector<Vec3>& points, const std::vector<Vec3i>& triangles,
                             int first_fixed, int max_pairs, std::vector<std::pair<int, int>>* pairs) {
  using Box = CGAL::Box_intersection_d::Box_with_info_d<double, 3, int>;
  auto box_of = [&](int t) {
    const Vec3i& f = triangles[t];
    double lo[3], hi[3];
    for (int d = 0; d < 3; ++d) {
      lo[d] = std::min({points[f[0]][d], points[f[1]][d], points[f[2]][d]});
      hi[d] = std::max({points[f[0]][d], points[f[1]][d], points[f[2]][d]});
    }
    return Box(lo, hi, t);
  };
  std::vector<Box> moved, all;
  for (int t = 0; t < first_fixed; ++t) moved.push_back(box_of(t));
  for (int t = 0; t < static_cast<int>(triangles.size()); ++t) all.push_back(box_of(t));
  int found = 0;
  // Closed boxes: touching boxes are reported, so touching triangles are tested exactly.
  auto callback = [&](const Box& a, const Box& b) {
    if (found >= max_pairs || a.info() == b.info()) return;
    // Each moved-moved pair arrives twice; test it once.
    if (b.info() < first_fixed && b.info() < a.info()) return;
    if (triangles_intersect(points, triangles[a.info()], triangles[b.info()])) {
      ++found;
      if (pairs) pairs->push_back({a.info(), b.info()});
    }
  };
  CGAL::box_intersection_d(moved.begin(), moved.end(), all.begin(), all.end(), callback,
                           std::ptrdiff_t(10), CGAL::Box_intersection_d::CLOSED);
  return found;
}

}  // namespace tw
