#pragma once
// Lower bounds on how far the points of two exposed triangles must move before the triangles
// intersect (in the sense of triangles_intersect, validity_checks.h). Collapse mode caches them per
// triangle (collapse_strategy.h): every point of a triangle is a fixed convex combination of its
// corners, so while no node has moved more than half such a bound, the pair cannot meet, and a
// move need not test it.
#include <vector>

#include "core/vec.h"

namespace tw {

// Triangles A and B sharing no corner: a lower bound on their distance (0 when they may touch).
double separation_lower_bound(const Vec3 A[3], const Vec3 B[3]);

// Triangles h and g (corner indices into pts) sharing one corner or one edge: a lower bound on
// the distance between the parts of them whose contact would be an intersection. Sharing an edge
// (p, q) with third corners r and s, they intersect only when folded onto each other (coplanar,
// r and s on one side of pq), and then s lies in (p, q, r), or r in (p, q, s), or segment ps
// meets qr, or qs meets pr: the bound is the least of those four distances. Sharing a corner,
// they intersect only when the edge opposite it in one meets the other: the least of those two
// distances. 0 when they share all three corners.
double corner_clearance(const std::vector<Vec3>& pts, const Vec3i& h, const Vec3i& g);

}  // namespace tw
