#pragma once
// Collapse mode: debris on an exposed face waits on that face ("pending") until some face's pending
// debris reaches collapse_move_fraction of its element's original volume; the next update then
// turns all pending debris into inward motion of the faces' nodes, so that the volume the solid
// loses equals the debris; tets that degenerate are removed (collapse_strategy.cpp says how).
#include <array>
#include <cstdint>
#include <vector>

#include "core/sort_unique.h"
#include "wear_strategy.h"

namespace tw {

class CollapseStrategy final : public WearStrategy {
 public:
  explicit CollapseStrategy(TetWall& wall);
  bool deposit(int slot, double q, const Vec3& wear_dir) override;
  bool receive_carried(int nb, int from, double share, const Vec3& u) override;
  bool idle() const override;
  void update(double time) override;
  void add_pending_of(int t, double& held) const override;
  void take_pending_of(int t, double& held) override;
  void add_held(CompensatedSum& held) const override;
  void add_stats(TetWallStats& s) const override;
  void save_state(StateWriter& w) const override;
  void load_state(StateReader& r) override;

  // Checkpointed fields, listed once for writing and reading.
  template <class Self, class V>
  static void state_fields(Self& s, V& v) {
    v(s.pending_, s.pending_faces_, s.pending_listed_, s.debt_, s.moves_, s.clamps_, s.rejected_,
      s.degenerate_removed_);
  }

 private:
  bool movable_face(int slot) const;   // some node of the face may move
  void add_pending(int slot, double q);
  // The face's pending debris is large enough for a move to realise (kResolvableFraction).
  bool resolvable(int slot) const;
  // The face's pending debris is resolvable and has reached its move threshold.
  bool ripe(int slot) const;
  void pay_debt();
  void tidy_pending();
  void pending_to_accumulators();
  // 0: valid; 1: a changed tet would not be positive; 2: the moved surface would intersect the
  // surface (involved gets the moved nodes of the intersecting triangles); 4: the tets around a
  // boundary edge would wrap past a full turn (edge_turns.h). (update() uses 3 for a move that
  // would not lose volume, 5 for a wrap that the smallest halving would still make.)
  int check_move(const std::vector<int>& moved, const std::vector<int>& affected, double s,
                 std::vector<int>& involved);
  // Would moving the nodes to pos(v) wrap the live tets around an edge of exposed triangle id
  // past a full turn, or fold one through zero (edge_turns.h)?
  template <class Pos>
  bool edge_wraps_in_move(int id, Pos pos) const;
  // Would the move at scale s wrap an edge of any exposed triangle at the moved nodes? (No
  // clearance is read or kept: a probe, not a check of a move to be made.)
  bool any_edge_wraps(const std::vector<int>& moved, double s);
  // The same answer from every pair that can intersect (check_move's filtered pass finds whether
  // one does; this one, run only then, on check_move's own list of moved triangles, lists the
  // pairs in the order that decides `involved`).
  int check_move_all_pairs(double s, double travel_after, std::vector<int>& involved);
  // Every tet in `affected` is still positively oriented with the moved nodes at scale s.
  bool orientations_hold(const std::vector<int>& affected, double s) const;
  // Node v at scale s of this move's displacement field (where it is when it does not move).
  Vec3 moved_position(int v, double s) const;
  // The exposed triangles at the moved nodes, sorted, each once (in scratch_tris_).
  std::vector<int>& triangles_at_moved(const std::vector<int>& moved);
  // sort_unique's marks, for ids below `ids`.
  IdMarks& id_mark(int ids);
  // Triangle id's cached clearance still holds once the surface has travelled travel_after.
  bool clearance_holds(int id, double travel_after) const;
  // Drops the clearances of the triangles near those the wall added since the last call.
  void forget_clearances_near_added();

  TetWall& w_;
  std::vector<double> pending_;           // per face slot, debris not yet moved
  std::vector<int> pending_faces_;
  std::vector<uint8_t> pending_listed_;
  // Some face ripened since the last update that moved: the next update moves (derived from pending_:
  // recomputed on load).
  bool ripe_ = false;
  double debt_ = 0.0;
  int64_t moves_ = 0, clamps_ = 0, rejected_ = 0, degenerate_removed_ = 0;

  // per-update scratch (not state)
  std::vector<Vec3> disp_;                // per node displacement of this move
  std::vector<int> node_mark_;            // per node local index, -1 when unused
  std::vector<uint8_t> blocked_;          // nodes held still for the rest of an update
  std::vector<double> travelled_;         // per node, distance moved in this update
  std::vector<double> travel_limit_;      // per node, most it may move in one update (derived)
  std::vector<int> local_of_;             // check_move: node -> corner index, -1 when unused
  std::vector<int> scratch_tris_, scratch_used_, scratch_around_, scratch_order_;
  std::vector<Vec3> scratch_pts_;
  std::vector<double> scratch_clearance_;
  std::vector<uint8_t> scratch_safe_;
  std::vector<int> moved_index_;          // check_move: triangle id -> index among the moved, or -1
  // Clearance cache (not state: empty after load, which only costs full checks). clearance_[T] is a
  // lower bound on how far points must move before exposed triangle T meets another exposed
  // triangle (its distance to those sharing no corner with it, corner_clearance for those around
  // its corners: clearance.h), taken when the surface had travelled travel_ = clearance_ref_[T]
  // (-1: unknown). travel_ sums, over the moves made, the largest node displacement of each, so no
  // point of the surface has moved more than travel_ - clearance_ref_[T] since; while 2 (travel
  // after the move - clearance_ref_[T]) < clearance_[T], T meets no triangle and is not tested.
  std::vector<double> clearance_, clearance_ref_;
  std::vector<double> no_measure_until_;  // travel before which T's clearance is not measured again
  double travel_ = 0.0, clearance_reach_ = 0.0, move_travel_ = 0.0;
  // The travel after which every clearance held has expired: max of clearance_ref_ + clearance_ / 2.
  double clearance_horizon_ = 0.0;
  std::vector<Vec3i> scratch_loc_;
  // update(): the volume cubic's coefficients of each tet in the move's affected list (same order).
  std::vector<std::array<double, 4>> coef_;
  IdMarks id_mark_;                       // sort_unique's marks (all clear between calls)
};

}  // namespace tw
