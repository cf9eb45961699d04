#pragma once
// Which walls may touch which particle: the wall side of the Verlet list. A wall joins particle i's
// list when its surface may lie within r_i + skin of the centre. The lists are rebuilt when the
// largest particle move plus the largest wall-surface move since the build (prescribed motion from
// the poses, wear from Wall::surface_change since the build's mark) exceeds the skin, so a wall off the list cannot reach
// its sphere, and the forces are bit for bit those of querying every wall every step.
//
// The lists keep their own reference positions, so they never force a rebuild of the particle
// list; they are not part of checkpoints (a resumed run rebuilds them, with the same results).
//
// Walls without a reach test (Wall::has_reach_test), rotating unbounded walls and walls beyond the
// first 64 are queried for every particle every step.
#include <cstdint>
#include <memory>
#include <vector>

#include "boundaries.h"
#include "particles.h"
#include "wall.h"

namespace tw {

class WallCandidates {
 public:
  using Walls = std::vector<std::shared_ptr<Wall>>;
  static constexpr size_t kTracked = 64;

  // True when the lists must be rebuilt before the next force evaluation.
  bool stale(const Particles& p, const PeriodicAxes& periodic, const Walls& walls, double skin) const;
  // The same test for a caller that measures the particles' moves in a pass of its own (the drift):
  // the positions at the build, or null when the lists are stale whatever the moves; and stale
  // given the largest squared move since the build over those positions.
  const Vec3* reference_positions(size_t n) const {
    return valid_ && ref_position_.size() == n ? ref_position_.data() : nullptr;
  }
  bool stale_after(size_t n, const Walls& walls, double skin, double largest_move2) const;
  // Marks each tracked wall's surface (Wall::mark_surface): the walls' later changes count from here.
  void build(const Particles& p, const Walls& walls, double skin);
  // After any change of the particle set or the walls.
  void invalidate() { valid_ = false; }

  // Bit w set: wall w (w < kTracked) may touch particle i. Untracked walls are always set.
  uint64_t mask(size_t i) const { return mask_[i]; }
  int64_t builds() const { return builds_; }

 private:
  struct Reference {
    bool tracked = false;
    Pose pose;             // at the build
    uint64_t mark = 0;     // Wall::mark_surface's token at the build
    double extent = 0.0;   // body-frame radius about the rotation centre (may be infinite)
  };
  // How far any surface point of the wall may have moved since the build (m).
  static double travel(const Wall& w, const Reference& ref);
  // False when the lists are stale whatever the particles did; else the square of how far a
  // particle may have moved since the build before they are (skin less the walls' travel).
  bool move_limit(size_t n, const Walls& walls, double skin, double& limit2) const;

  std::vector<uint64_t> mask_;
  std::vector<Vec3> ref_position_;
  std::vector<Reference> ref_;
  double skin_ = 0.0;
  int64_t builds_ = 0;
  bool valid_ = false;
};

}  // namespace tw
