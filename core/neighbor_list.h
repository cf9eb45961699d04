#pragma once
// Verlet neighbour list built by linked cells (cost linear in the particle count). A half list:
// each pair (i, j), i < j, appears once under i, with its contact springs. The list is rebuilt when
// any particle has moved more than half the skin since the last build; histories of pairs that
// persist are carried over. Forces are gathered per particle in a fixed order, so results do not
// depend on the thread count.
#include <cstdint>
#include <vector>

#include "boundaries.h"
#include "contact_laws.h"
#include "particles.h"

namespace tw {

class NeighborList {
 public:
  // CSR half list: pairs of i are [start[i], start[i+1]).
  std::vector<uint32_t> start;
  std::vector<uint32_t> partner;          // j of each pair
  std::vector<uint8_t> touching;          // per pair: in contact at the last force evaluation
  // Per-pair springs, one column per kind the contact law has (set_springs); the others stay empty,
  // so a law that is off costs no memory traffic.
  std::vector<Vec3> sliding, rolling;
  std::vector<double> torsion;
  // Reverse index: pairs in which particle j is the partner, [rstart[j], rstart[j+1]).
  std::vector<uint32_t> rstart;
  std::vector<uint32_t> rpair;
  // Per pair, its place in the reverse index (rpair[rslot[k]] == k): the pair loop writes each
  // pair's reaction there, so the partner's gather reads them in a row. Derived, not saved.
  std::vector<uint32_t> rslot;

  double skin = 0.0;
  int64_t builds = 0;

  // Which spring columns exist (before the first build).
  void set_springs(bool sliding_law, bool rolling_law, bool torsion_law);

  // True when a rebuild is needed (moved more than skin/2, particle count changed, or forced).
  bool needs_rebuild(const Particles& p, const PeriodicAxes& periodic) const;
  // The same test for a caller that measures the moves in a pass of its own over the particles
  // (the drift): the positions at the last build, or null when a rebuild is due whatever the moves;
  // and needs_rebuild given the largest squared move since the build over those positions.
  const Vec3* reference_positions(size_t n) const {
    return valid_ && ref_position_.size() == n ? ref_position_.data() : nullptr;
  }
  bool needs_rebuild_after(size_t n, double largest_move2) const {
    return !valid_ || n != ref_position_.size() || largest_move2 > 0.25 * skin * skin;
  }
  void build(const Particles& p, const PeriodicAxes& periodic);
  void invalidate() { valid_ = false; }
  // After particles were deleted: old index -> new index (-1 for deleted), keeps histories.
  void remap(const std::vector<int64_t>& new_index);

  void save_state(StateWriter& w) const;
  void load_state(StateReader& r);

 private:
  void fill_reverse_slots();  // rslot from rpair
  std::vector<Vec3> ref_position_;   // positions at the last build
  bool valid_ = false;
  bool has_sliding_ = true, has_rolling_ = true, has_torsion_ = true;
  // Resizes the present spring columns to n pairs (new entries zero).
  void size_springs(size_t n);
  // Scratch reused between builds (not state).
  std::vector<uint32_t> cell_start_, cell_items_, count_;
  std::vector<std::vector<uint32_t>> block_pairs_;  // per block of particles: their new pairs
};

}  // namespace tw
