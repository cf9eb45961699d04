// Service-life extrapolation on the tetrahedral wall (see tet_wall.h): the debris field that a
// flow window leaves on the exposed faces, and the jump that books that field, scaled, as
// extrapolated debris through the same rules as contact debris.
#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

#include "tet_wall.h"

namespace tw {

void TetWall::record_debris_field(bool on) {
  recording_ = on;
  const size_t slots = 4 * tets_.size();
  if (on) {
    field_.volume_m3.assign(slots, 0.0);
    field_.weighted_point.assign(slots, Vec3::Zero());
    field_.weighted_inward.assign(slots, Vec3::Zero());
  } else {
    field_ = DebrisField();
  }
}

TetWall::DebrisField TetWall::take_debris_field() {
  if (!recording_) throw std::logic_error("tet wall: take_debris_field() needs record_debris_field(true) first");
  DebrisField out = std::move(field_);
  record_debris_field(true);
  return out;
}

// Debris of a face that went: it passes through the removed tets behind that face along u (the
// carry rule's geometry: across faces whose area vector has a . u > 0, to neighbours whose
// centroid lies further along u, in shares a . u) until it reaches live tets, where it is booked
// on the face it crosses. What reaches the mesh boundary, or runs past the forwarding bound,
// found no material: lost.
void TetWall::pass_through_removed(int from, double q, const Vec3& u) {
  struct Packet {
    int tet;
    double q;
  };
  std::vector<Packet> queue{{from, q}};
  constexpr int kMaxForwards = 4096;
  for (size_t head = 0; head < queue.size(); ++head) {
    const Packet p = queue[head];
    if (static_cast<int>(head) >= kMaxForwards) {
      ++carry_hits_;
      lost_.add(p.q);
      continue;
    }
    const Tet& e = tets_[p.tet];
    const Vec3 c = centroid(p.tet);
    int nbs[4], faces[4];
    double w[4], sum = 0.0;
    int n = 0;
    for (int k = 0; k < 4; ++k) {
      const Across to = across(p.tet, k);   // with joined ends, also across the seam
      if (to.tet < 0) continue;
      const double wk =
          triangle_area_vector(nodes_[e[kTetFace[k][0]]], nodes_[e[kTetFace[k][1]]], nodes_[e[kTetFace[k][2]]]).dot(u);
      if (!(wk > 0.0) || !((centroid(to.tet) + to.offset - c).dot(u) > 0.0)) continue;
      nbs[n] = to.tet, faces[n] = to.face, w[n] = wk, sum += wk, ++n;
    }
    if (n == 0 || !(sum > 0.0)) {
      lost_.add(p.q);
      continue;
    }
    double given = 0.0;
    for (int i = 0; i < n; ++i) {
      const double share = (i + 1 == n) ? p.q - given : p.q * (w[i] / sum);
      given += share;
      if (alive_[nbs[i]])
        book_on_face(4 * nbs[i] + faces[i], share, share * u);
      else
        queue.push_back({nbs[i], share});
    }
  }
}

void TetWall::extrapolate(const std::vector<double>& volume_m3, const std::vector<Vec3>& inward, double time) {
  const size_t slots = 4 * tets_.size();
  if (volume_m3.size() != slots || inward.size() != slots)
    throw std::invalid_argument("tet wall: extrapolate() needs one value per face slot (" + std::to_string(slots) +
                                "), got " + std::to_string(volume_m3.size()));
  for (size_t s = 0; s < slots; ++s) {
    const double q = volume_m3[s];
    if (!(q >= 0.0) || !std::isfinite(q))
      throw std::invalid_argument("tet wall: extrapolated debris must be finite and >= 0, got " + std::to_string(q) +
                                  " on face slot " + std::to_string(s));
  }
  for (size_t s = 0; s < slots; ++s) {
    const double q = volume_m3[s];
    if (q == 0.0) continue;
    total_.add(q);
    extrapolated_.add(q);
    const double n = inward[s].norm();
    if (face_tri_[s] >= 0) {
      const Vec3 dir = (n > 0.0 && std::isfinite(n)) ? Vec3(inward[s] / n) : Vec3(-mesh_.normal(face_tri_[s]));
      book_on_face(static_cast<int>(s), q, q * dir);
      continue;
    }
    // The face went during the window or an earlier jump: what wore it now wears what lies behind.
    const int t = static_cast<int>(s / 4), k = static_cast<int>(s % 4);
    const Tet& e = tets_[t];
    const Vec3 outward = triangle_area_vector(nodes_[e[kTetFace[k][0]]], nodes_[e[kTetFace[k][1]]],
                                              nodes_[e[kTetFace[k][2]]]).normalized();
    const Vec3 u = (n > 0.0 && std::isfinite(n)) ? Vec3(inward[s] / n) : Vec3(-outward);
    if (alive_[t]) {  // not exposed, yet its tet lives (no such face is recorded): book it there
      add_debris(t, q, q * u);
      continue;
    }
    pass_through_removed(t, q, u);
  }
  update(time);
}

double TetWall::extrapolation_scale_limit(const std::vector<double>& volume_m3, double fraction,
                                          double length_cap_m) const {
  const size_t slots = 4 * tets_.size();
  if (volume_m3.size() != slots)
    throw std::invalid_argument("tet wall: extrapolation_scale_limit() needs one value per face slot");
  double limit = std::numeric_limits<double>::infinity();
  for (size_t s = 0; s < slots; ++s) {
    const double q = volume_m3[s];
    if (!(q > 0.0) || (face_flags_[s] & kNowear)) continue;
    const int t = static_cast<int>(s / 4), k = static_cast<int>(s % 4);
    const Tet& e = tets_[t];
    // A face that went is measured at its last place: its debris lands just behind (extrapolate()).
    const double area =
        triangle_area_vector(nodes_[e[kTetFace[k][0]]], nodes_[e[kTetFace[k][1]]], nodes_[e[kTetFace[k][2]]]).norm();
    if (!(area > 0.0)) continue;
    const double height = 3.0 * std::max(vol_[t], 0.0) / area;
    const double allowed = fraction * std::min(height > 0.0 ? height : 3.0 * vol0_[t] / area, length_cap_m);
    limit = std::min(limit, allowed * area / q);
  }
  return limit;
}

// The same per-slot quantity as extrapolation_scale_limit() (allowed * area, computed in the same
// order), kept per slot so that a caller can bound the wear front's mean advance over a region.
std::vector<double> TetWall::extrapolation_allowed_volumes(const std::vector<double>& volume_m3, double fraction,
                                                           double length_cap_m) const {
  const size_t slots = 4 * tets_.size();
  if (volume_m3.size() != slots)
    throw std::invalid_argument("tet wall: extrapolation_allowed_volumes() needs one value per face slot (" +
                                std::to_string(slots) + "), got " + std::to_string(volume_m3.size()));
  std::vector<double> out(slots, 0.0);
  for (size_t s = 0; s < slots; ++s) {
    const double q = volume_m3[s];
    if (!(q > 0.0) || (face_flags_[s] & kNowear)) continue;
    const int t = static_cast<int>(s / 4), k = static_cast<int>(s % 4);
    const Tet& e = tets_[t];
    const double area =
        triangle_area_vector(nodes_[e[kTetFace[k][0]]], nodes_[e[kTetFace[k][1]]], nodes_[e[kTetFace[k][2]]]).norm();
    if (!(area > 0.0)) continue;
    const double height = 3.0 * std::max(vol_[t], 0.0) / area;
    const double allowed = fraction * std::min(height > 0.0 ? height : 3.0 * vol0_[t] / area, length_cap_m);
    out[s] = allowed * area;
  }
  return out;
}

}  // namespace tw
