#pragma once
// Exact geometric predicates for the tetrahedral wall (CGAL's exact-predicates kernel). All CGAL
// code of the tet wall lives in validity_checks.cpp, which takes ~35 s to compile; this header
// keeps CGAL out of every other file.
#include <utility>
#include <vector>

#include "core/vec.h"

namespace tw {

// The corners triangles h and g share: hs[k] and gs[k] are the k-th shared corner's positions in h
// and in g. Returns how many they share (3: the same triangle).
inline int shared_corners(const Vec3i& h, const Vec3i& g, int hs[3], int gs[3]) {
  int n = 0;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j)
      if (h[i] == g[j]) {
        hs[n] = i;
        gs[n] = j;
        ++n;
      }
  return n;
}

// Exact sign of det[b-a, c-a, d-a]: +1 positive volume, 0 degenerate (coplanar), -1 inverted.
int exact_tet_orientation(const Vec3& a, const Vec3& b, const Vec3& c, const Vec3& d);

// True when triangles i and j of (points, triangles) intersect other than in what they share:
// triangles sharing an edge intersect only when they fold onto each other (coplanar, third
// vertices on the same side); triangles sharing a vertex intersect when the edge opposite it in
// one meets the other; otherwise any contact counts. (The rules of CGAL's
// Polygon_mesh_processing::does_self_intersect, applied to a triangle soup with shared indices.)
bool triangles_intersect(const std::vector<Vec3>& points, const Vec3i& a, const Vec3i& b);

// Pairs (i, j) with i in [0, first_fixed) and j anywhere, i != j, that intersect in the sense of
// triangles_intersect: the triangles [0, first_fixed) are the ones that moved, the rest the
// unmoved neighbourhood they are checked against. Boxes prune the pairs (CGAL box_intersection_d).
// Returns the number of intersecting pairs found (stops at max_pairs); `pairs`, when given, gets
// them.
int count_soup_intersections(const std::vector<Vec3>& points, const std::vector<Vec3i>& triangles,
                             int first_fixed, int max_pairs = 1,
                             std::vector<std::pair<int, int>>* pairs = nullptr);

}  // namespace tw
