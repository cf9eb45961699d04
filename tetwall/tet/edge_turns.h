#pragma once
// The turn of the solid around an edge: the sum of the dihedral angles of the live tets at it.
//
// Positive tets and an embedded exposed surface do not make a valid mesh by themselves. A collapse
// move can carry a surface node's star over its neighbours: each tet stays positive and the two
// exposed faces at a boundary edge still meet only along it, but the tets around that edge now
// turn through more than a full circle, so two sheets of solid lie over one place. Seen from the
// exposed faces alone the wrapped edge is a sharp ridge like any other (their normals point the
// same ways); only the turn tells them apart. The overlap shows once a removal exposes a face of
// the hidden sheet: the surface then passes through itself. A boundary edge of a valid mesh turns
// through less than 2 pi (an open fan of tets), an interior edge through exactly 2 pi.
#include <cmath>
#include <numbers>

#include "core/vec.h"

namespace tw {

// Interior angle of tet (a, b, c, d) at its edge ab: the angle between its faces abc and abd, in
// [0, pi].
inline double dihedral_angle(const Vec3& a, const Vec3& b, const Vec3& c, const Vec3& d) {
  const Vec3 e = b - a;
  const Vec3 u = cross(e, c - a), w = cross(e, d - a);  // normals of the two faces, both about e
  return std::atan2(cross(u, w).norm(), u.dot(w));
}

// A boundary edge turns through less than a full circle; one whose tets' angles reach it (to
// rounding: each angle is good to ~1e-15) has wrapped, or is a fold that leaves no exterior angle.
inline bool turns_full_circle(double turn) { return !(turn < 2.0 * std::numbers::pi * (1.0 - 1e-12)); }

// The interior angle of the solid at a boundary edge pq, in [0, 2 pi), from the two exposed faces
// that meet there: (p, q, r) in its own outward order ((q - p) x (r - p) points out of the solid)
// and the face across the edge, whose third corner is s. Seen from the faces alone this is the
// turn modulo 2 pi: a wrapped edge (turn 2 pi + d) looks like a sharp ridge (d).
inline double interior_angle(const Vec3& p, const Vec3& q, const Vec3& r, const Vec3& s) {
  const Vec3 e = (q - p).normalized();
  const Vec3 u = (r - p) - (r - p).dot(e) * e, w = (s - p) - (s - p).dot(e) * e;
  // The solid lies on the side of face pqr away from its normal, which e x u points along: from u
  // the interior is reached turning clockwise about e.
  const double a = -std::atan2(e.dot(cross(u, w)), u.dot(w));
  return a < 0.0 ? a + 2.0 * std::numbers::pi : a;
}

// Does a move that takes an edge's interior angle (face-based, above) from `before` to `after`
// wrap it past a full turn or fold it through zero? The turn changes continuously, and the
// faces see it modulo 2 pi, so the change is taken as the one of magnitude below pi: a valid edge
// (0 < before < 2 pi) wraps where before + change leaves (0, 2 pi). `ambiguous` is set where the
// change is too large (over pi / 2) to be told from one the other way round: the caller then sums
// the tets.
inline bool interior_angle_wraps(double before, double after, bool& ambiguous) {
  constexpr double pi = std::numbers::pi;
  double change = after - before;
  if (change > pi) change -= 2.0 * pi;
  if (change <= -pi) change += 2.0 * pi;
  ambiguous = std::abs(change) > 0.5 * pi;
  const double turn = before + change;
  return !(turn > 0.0) || turns_full_circle(turn);
}

}  // namespace tw
