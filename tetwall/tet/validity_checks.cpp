// The only CGAL translation unit of the tetrahedral wall (exact predicates, box intersection).
#include "validity_checks.h"

#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/box_intersection_d.h>

#include <algorithm>

namespace tw {

namespace {

using K = CGAL::Exact_predicates_inexact_constructions_kernel;
using Point = K::Point_3;
using Segment = K::Segment_3;
using Triangle = K::Triangle_3;

Point P(const Vec3& x) { return Point(x.x(), x.y(), x.z()); }

}  // namespace

int exact_tet_orientation(const Vec3& a, const Vec3& b, const Vec3& c, const Vec3& d) {
  switch (CGAL::orientation(P(a), P(b), P(c), P(d))) {
    case CGAL::POSITIVE: return 1;
    case CGAL::NEGATIVE: return -1;
    default: return 0;
  }
}

bool triangles_intersect(const std::vector<Vec3>& pts, const Vec3i& h, const Vec3i& g) {
  // Shared vertices: positions in h and g.
  int hs[3], gs[3], n_shared = 0;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j)
      if (h[i] == g[j]) {
        hs[n_shared] = i;
        gs[n_shared] = j;
        ++n_shared;
      }
  if (n_shared >= 3) return true;  // the same triangle twice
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
