#include "wall_candidates.h"

#include <algorithm>
#include <cmath>

namespace tw {

double WallCandidates::travel(const Wall& w, const Reference& ref) {
  const Pose& now = w.pose();
  const SurfaceChange change = w.surface_change(ref.mark);
  if (change.jumps != 0) return std::numeric_limits<double>::infinity();
  // x_world = c + R (x_body - c) + t, so a body point moves by (R1 - R0)(x_body - c) + (t1 - t0).
  double d = (now.translation - ref.pose.translation).norm() + change.travel_m;
  const Mat3 dR = now.rotation - ref.pose.rotation;
  if (!dR.isZero(0.0)) d += dR.norm() * ref.extent;  // the Frobenius norm bounds the spectral norm
  return d;
}

bool WallCandidates::move_limit(size_t n, const Walls& walls, double skin, double& limit2) const {
  if (!valid_ || skin != skin_ || ref_.size() != walls.size() || ref_position_.size() != n) return false;
  double wall_move = 0.0;
  for (size_t w = 0; w < walls.size(); ++w)
    if (ref_[w].tracked) wall_move = std::max(wall_move, travel(*walls[w], ref_[w]));
  if (!(wall_move <= skin)) return false;
  // A sphere off wall w's list was at least r + skin from it: it can touch only after the two
  // have closed that gap, which needs (particle move) + (wall move) > skin.
  const double limit = skin - wall_move;
  limit2 = limit * limit;
  return true;
}

bool WallCandidates::stale_after(size_t n, const Walls& walls, double skin, double largest_move2) const {
  double limit2 = 0.0;
  return !move_limit(n, walls, skin, limit2) || largest_move2 > limit2;
}

bool WallCandidates::stale(const Particles& p, const PeriodicAxes& periodic, const Walls& walls,
                           double skin) const {
  const size_t n = p.size();
  double limit2 = 0.0;
  if (!move_limit(n, walls, skin, limit2)) return true;
  int moved = 0;
#pragma omp parallel for schedule(static) reduction(| : moved)
  for (size_t i = 0; i < n; ++i) {
    const Vec3 d = periodic.any() ? periodic.wrap_delta(p.position[i] - ref_position_[i])
                                  : Vec3(p.position[i] - ref_position_[i]);
    if (d.squaredNorm() > limit2) moved |= 1;
  }
  return moved != 0;
}

void WallCandidates::build(const Particles& p, const Walls& walls, double skin) {
  const size_t nw = walls.size();
  ref_.assign(nw, Reference{});
  uint64_t always = 0;
  for (size_t w = 0; w < nw; ++w) {
    Reference& r = ref_[w];
    Wall& wall = *walls[w];
    r.pose = wall.pose();
    r.mark = wall.mark_surface();
    const bool rotating = wall.motion().angular_speed_rad_s != 0.0;
    r.extent = wall.extent_about(wall.pose().centre);  // travel() rotates about the pose centre
    // A rotating unbounded wall would need a rebuild every step: it is queried every step instead.
    r.tracked = w < kTracked && wall.has_reach_test() && (!rotating || std::isfinite(r.extent));
    if (!r.tracked && w < kTracked) always |= uint64_t(1) << w;
  }
  const size_t n = p.size();
  mask_.assign(n, always);
  // Slightly more than r + skin: pose transforms round, and the move limits are inclusive.
  const double margin = 1.01 * skin;
#pragma omp parallel for schedule(dynamic, 256)
  for (size_t i = 0; i < n; ++i) {
    uint64_t m = always;
    for (size_t w = 0; w < nw && w < kTracked; ++w)
      if (ref_[w].tracked && walls[w]->may_reach(p.position[i], p.radius[i] + margin)) m |= uint64_t(1) << w;
    mask_[i] = m;
  }
  ref_position_ = p.position;
  skin_ = skin;
  valid_ = true;
  ++builds_;
}

}  // namespace tw
