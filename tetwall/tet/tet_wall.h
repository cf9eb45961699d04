#pragma once
// The tetrahedral volume wall: a tet mesh that loses material as Archard debris accumulates.
//
// Geometry. The exposed surface (faces of live tets with no live neighbour across them, wound
// outward) is the contact geometry: a TriangleMesh whose triangles are exactly those faces, with
// a map triangle id <-> face slot (4 * tet + local face). When tets go, the surface is updated
// locally (their exposed triangles removed, the faces of live neighbours they uncover added).
//
// Debris. deposit() books a contact's debris on the tet owning the touched face, and on its
// "wear direction" (the debris-weighted inward contact normal). Every update_interval_steps steps
// end_step() applies what accumulated:
//  - removal mode: a tet whose debris reaches its volume is removed; the excess is carried to the
//    live tets BEHIND it along its wear direction (carry rule, see tet_wall.cpp), which may cascade.
//  - collapse mode (collapse_strategy.cpp): the exposed nodes of the touched faces move inward so that the
//    swept volume equals the debris; tets that degenerate are removed, their remaining volume booked.
//
// The two modes are two WearStrategy classes (removal_strategy.h, collapse_strategy.h), one chosen
// from params.mode when the wall is built; the wall keeps the mesh, the accumulators, the cascade,
// the topology and the balances that both share.
//
// Nothing lost (two exact balances, each term reported by stats()):
//   total_debris = removed_volume + held_debris + lost_debris + unwearable_debris + fragment_debris
//   initial_volume = live_volume + removed_volume + fragment_volume
// removed_volume: volume taken by wear (whole tets in removal mode; swept volume plus the remaining
//   volume of degenerate tets in collapse mode); held_debris: debris booked on live tets (removal)
//   or not yet turned into node motion (collapse; minus a debt of at most one degenerate tet's
//   remaining volume, repaid by the next debris); lost_debris: debris that found no material (the
//   excess behind a tet with nothing live behind it, i.e. after breakthrough, or debris on a
//   triangle that no longer exists); unwearable_debris: debris that arrived on `nowear` faces;
//   fragment_volume: the volume of live tets that fell off as fragments; fragment_debris: the
//   debris those tets held (it had worn part of the fragment, which left in one piece).
//
// Fragments: live parts without face-connection to the anchor (tets with an `anchor` face; with no
// anchor faces, the largest part by original volume) are removed and reported. Found by a local
// search from the neighbours of each removed tet (tet_wall_topology.cpp), never a whole-mesh sweep.
//
// Holes: holes = b1 of the live solid X (the union of the closed live tets), a change of
// the exposed surface's topology: b1 = b0(X) - chi(X) + b2(X), chi = V - E + F - T counted over
// the simplices of live tets and kept incrementally, b0(X) the parts of X counted through shared
// nodes (face-connected components that touch at a node or edge are one part of X), b2(X) the
// cavities: regions of removed tets, face-connected through removed tets, that reach neither the
// mesh boundary nor a removed tet that does (removal mode reaches every tet it removes through
// faces, so it has none; collapse mode can flatten a tet whose faces are all covered). A hole event
// is reported when holes rises in an update, at the centroid of the removed tets that opened it,
// numbered 1, 2, ... in opening order, never reused; when holes falls (a loop of material is cut,
// or a cavity closes a loop), the most recently opened hole still counted is logged as closed.
// b1 counts tunnels too: a channel of removed tets under a bridge of material on the worn face is a
// loop that stays on one side of the wall. Each opening event says which it is (`through`: the
// removed space near it reaches two boundary faces, as meshed, that are back to back and more than
// 143 degrees apart, a plate's top and bottom; the cut ends of a periodic slice do not count).
#include <array>
#include <cmath>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "core/triangle_mesh.h"
#include "core/wall.h"
#include "tet_mesh.h"
#include "wear_strategy.h"

namespace tw {

enum class TetWallMode : int { remove = 0, collapse = 1 };

struct TetWallParams {
  TetWallMode mode = TetWallMode::remove;
  // Geometry updates every this many steps; deposits accumulate in between (>= 1).
  int update_interval_steps = 1;
  // Collapse mode: a tet is degenerate (and removed) below this fraction of its original volume.
  double collapse_min_volume_fraction = 0.05;
  // Collapse mode: pending debris turns into node motion once some face's pending debris reaches
  // this fraction of its element's original volume (0: at every update). Larger: fewer moves (each
  // costs cubics and validity checks around its nodes), so far cheaper at low wear rates. The
  // default 1e-3 lets the surface lag the debris by at most a thousandth of an element per face (5
  // um on 5 mm elements, below a contact's overlap) and makes slow wear cost what removal does
  // (`bench wear`: 1.0-1.3x, against 1.9-2.7x at 0); where one update's debris is more than that
  // (fast wear) it moves at every update as 0 does (docs/collapse_mode.md, "Deferred moves").
  double collapse_move_fraction = 1e-3;
  // Collapse mode: a move's validity check skips the pairs of triangles that cannot meet (cached
  // clearances: collapse_strategy.cpp, check_move), with the same answers as testing every pair.
  // Off only to check that claim.
  bool collapse_filtered_checks = true;
  // Options of the exposed surface's contact geometry.
  TriangleMeshOptions surface;
};

// Neumaier-compensated running sum: long accumulations stay exact to rounding (Neumaier 1974,
// ZAMM 54:39), which the 1e-12 balance needs over millions of deposits.
struct CompensatedSum {
  double sum = 0.0, comp = 0.0;
  void add(double x) {
    const double t = sum + x;
    comp += (std::abs(sum) >= std::abs(x)) ? (sum - t) + x : (x - t) + sum;
    sum = t;
  }
  double value() const { return sum + comp; }
};

struct TetFragmentEvent {
  double time_s = 0.0;
  double volume_m3 = 0.0;   // geometric volume of the live tets that fell off
  double debris_m3 = 0.0;   // debris they held
  int64_t elements = 0;
  Vec3 centroid = Vec3::Zero();  // volume-weighted, body frame
};
static_assert(sizeof(TetFragmentEvent) == 4 * 8 + 24, "TetFragmentEvent is written as raw bytes: keep it padding-free");

struct TetHoleEvent {
  double time_s = 0.0;
  Vec3 position = Vec3::Zero();  // centroid of the removed tets that opened it, body frame
  int holes_after = 0;
  int32_t number = 0;            // 1, 2, ... in the order holes opened, never reused (also fills
                                 // what would be padding: checkpoints write the events as raw bytes)
  int32_t elements = 0;          // removed tets in the cluster that opened (or closed) it
  // 1: the open space of removed tets near it (six element sizes) reaches the wall's boundary on
  // opposite sides (two boundary faces as meshed, back to back, outward normals more than 143
  // degrees apart; periodic cut faces left out): a hole through the wall. 0: a tunnel, a loop that
  // stays on one side (a channel of removed tets under a bridge of material at the worn face); b1
  // counts it as well, but nothing passes through the wall there.
  int32_t through = 0;
};
static_assert(sizeof(TetHoleEvent) == 8 + 24 + 4 + 4 + 4 + 4, "TetHoleEvent is written as raw bytes: keep it padding-free");

struct TetWallStats {
  double total_debris_m3 = 0, removed_volume_m3 = 0, held_debris_m3 = 0, lost_debris_m3 = 0;
  double unwearable_debris_m3 = 0, fragment_volume_m3 = 0, fragment_debris_m3 = 0;
  double initial_volume_m3 = 0, live_volume_m3 = 0;
  int64_t live_elements = 0, removed_elements = 0, fragment_elements = 0;
  int64_t components = 0, holes = 0, euler_characteristic = 0, cavities = 0;
  int64_t updates = 0;
  int64_t stale_features = 0;       // deposits on triangles that no longer exist (booked as lost)
  int64_t carry_limit_hits = 0;     // cascades that hit the forwarding bound (excess booked as lost)
  int64_t collapse_moves = 0, collapse_clamps = 0, collapse_rejected_moves = 0;
  int64_t degenerate_removed = 0;
  double collapse_debt_m3 = 0;
  double extrapolated_debris_m3 = 0;  // debris booked by service-life jumps (part of total_debris_m3)
  double update_time_s = 0;         // wall-clock time spent in geometry updates (not checkpointed)
};

class TetWall : public Wall {
 public:
  // nodes #N (m, body frame), tets #M x 4; anchor_faces / nowear_faces: triangles (node triples,
  // any winding) that must be boundary faces of the mesh. Negative tets are renumbered positive;
  // throws std::invalid_argument for bad indices, degenerate tets, faces shared by three tets,
  // group faces that are not on the boundary, or mesh parts that are not anchored.
  TetWall(std::vector<Vec3> nodes, std::vector<Tet> tets, const std::vector<Vec3i>& anchor_faces = {},
          const std::vector<Vec3i>& nowear_faces = {}, TetWallParams params = TetWallParams());
  ~TetWall() override;
  // The strategy refers to its wall: a wall stays where it was built.
  TetWall(const TetWall&) = delete;
  TetWall& operator=(const TetWall&) = delete;

  std::string kind() const override { return "tet"; }
  void touches_after(const Vec3& x, double r, int64_t previous, std::vector<WallTouch>& out) const override;
  double contact_cost() const override { return mesh_.contact_cost(); }
  bool has_reach_test() const override { return true; }
  bool may_reach(const Vec3& x, double reach) const override {
    const Vec3 xb = pose_.to_body(x);
    return mesh_.may_reach(xb, reach) ||
           (joined_ && (mesh_.may_reach(xb + shift_, reach) || mesh_.may_reach(xb - shift_, reach)));
  }
  double extent_about(const Vec3& centre) const override { return mesh_.extent_about(centre); }
  // Element removal adds only faces inside the old solid (no jump); collapse moves count as travel.
  uint64_t mark_surface() override { return mesh_.start_window(); }
  SurfaceChange surface_change(uint64_t since) const override { return {mesh_.travel_since(since), 0}; }
  bool wearable() const override { return true; }
  void deposit(const WallContactRecord& c, double debris_m3) override;
  void end_step(double t, int64_t step) override;
  void surface(std::vector<Vec3>& vertices, std::vector<Eigen::Vector3i>& triangles) const override;
  // Per exposed triangle (order of surface()): debris_fraction of the owning tet, owner tet id.
  std::vector<WallField> surface_fields() const override;
  void save_state(StateWriter& w) const override;
  void load_state(StateReader& r) override;

  // Applies the accumulated debris now (end_step calls it on its schedule).
  void update(double t);

  // --- results -----------------------------------------------------------------------------------
  TetWallStats stats() const;
  const std::vector<TetFragmentEvent>& fragments() const { return fragments_; }
  const std::vector<TetHoleEvent>& hole_events() const { return hole_events_; }
  // Holes counted before that closed again (number: the hole that closed; holes_after: the count).
  const std::vector<TetHoleEvent>& hole_closings() const { return hole_closings_; }
  // The live volume mesh for output: all nodes (world frame), live tets, and per live tet the
  // fraction of its original volume that wear has consumed (held debris, plus in collapse mode
  // the volume it lost to node motion).
  void live_tets(std::vector<Vec3>& nodes_world, std::vector<Tet>& tets,
                 std::vector<double>& debris_fraction, std::vector<int>& ids) const;

  // --- service-life extrapolation (tet_wall_extrapolation.cpp) ----------------------------------
  // The debris field: per face slot (4 * tet + local face), the debris contacts gave it since the
  // last take, with its debris-weighted contact point (body frame) and inward direction. Kept only
  // while recording is on (off by default: a run without extrapolation pays nothing). Not part of
  // the checkpoint: the extrapolating runner takes it at every window boundary and checkpoints
  // only at jumps.
  struct DebrisField {
    std::vector<double> volume_m3;
    std::vector<Vec3> weighted_point, weighted_inward;  // sums of q * point, q * inward unit normal
  };
  void record_debris_field(bool on);
  bool records_debris_field() const { return recording_; }
  // Returns the field gathered since the last take (or since recording began) and starts afresh.
  DebrisField take_debris_field();
  // Books volume_m3[s] (>= 0) on face slot s as extrapolated debris: on the face itself while it is
  // exposed; when its tet went, carried through the removed tets behind it along inward[s] onto
  // the live material there (what wore the face now wears what lies behind), or booked as lost
  // when there is none (the wear front broke through). Then applies it at
  // once through the mode's removal, carry, hole and fragment rules. The balance gains the
  // extrapolated term: total_debris includes it, extrapolated_debris_m3 reports it.
  void extrapolate(const std::vector<double>& volume_m3, const std::vector<Vec3>& inward, double time);
  // The largest factor s for which debris s * volume_m3[s] advances no exposed face further than
  // `fraction` of min(its element's height over that face, length_cap_m): the geometric bound of a
  // jump (advance = debris / face area). Infinite when no exposed face receives debris.
  double extrapolation_scale_limit(const std::vector<double>& volume_m3, double fraction, double length_cap_m) const;
  // Per face slot, the debris volume that would advance it by exactly `fraction` of min(its
  // element's height over that face, length_cap_m) (fraction x that length x face area), for every
  // slot that extrapolation_scale_limit() bounds (debris > 0 on a wearable face); 0 elsewhere. So
  // extrapolation_scale_limit() = min over those slots of allowed / volume, and a bound on the
  // wear front averaged over a region is sum(allowed) / sum(volume) there (tetwear's cell bound).
  std::vector<double> extrapolation_allowed_volumes(const std::vector<double>& volume_m3, double fraction,
                                                    double length_cap_m) const;

  // --- inspection (tests, bindings) --------------------------------------------------------------
  const TetWallParams& params() const { return params_; }
  const TriangleMesh& exposed_surface() const { return mesh_; }
  int node_count() const { return static_cast<int>(nodes_.size()); }
  int tet_count() const { return static_cast<int>(tets_.size()); }
  const std::vector<Vec3>& nodes() const { return nodes_; }
  const std::vector<Tet>& tets() const { return tets_; }
  bool alive(int t) const { return alive_[t] != 0; }
  bool anchored(int t) const { return anchored_[t] != 0; }
  double volume(int t) const { return vol_[t]; }
  double original_volume(int t) const { return vol0_[t]; }
  double debris(int t) const { return debris_[t]; }
  // Debris held on tet t's faces outside its accumulator (collapse mode's pending debris; 0 in
  // removal mode).
  double pending_debris(int t) const {
    double held = 0.0;
    strategy_->add_pending_of(t, held);
    return held;
  }
  int neighbour(int t, int k) const { return adj_[t][k]; }
  // Triangle id of local face k of tet t in exposed_surface(), or -1 when not exposed.
  int triangle_of(int t, int k) const { return face_tri_[4 * t + k]; }
  // Face slot (4 * tet + local face) of an exposed triangle, or -1.
  int face_of_triangle(int tri) const;
  bool nowear_face(int t, int k) const { return (face_flags_[4 * t + k] & kNowear) != 0; }
  // A wall cut from a periodic solid (an axial slice of a mill liner, its end faces meshed alike)
  // has boundary faces that are no side of the real wall: each lies against its translate by the
  // period. Marks every boundary face whose three nodes, moved by +-shift (body frame), are the
  // nodes of another boundary face to within `tolerance` (m); returns how many. A hole whose
  // removed space reaches such faces only is a tunnel along the period, not a hole through.
  int mark_periodic_cut_faces(const Vec3& shift, double tolerance);
  bool periodic_cut_face(int t, int k) const { return (face_flags_[4 * t + k] & kPeriodicCut) != 0; }
  int periodic_cut_faces() const;   // how many are marked
  // Joins those cut ends (tet_wall_periodic.cpp): the wall becomes the periodic solid it was cut
  // from, for wear and contact. Each end face is paired with its translate; a paired face is exposed
  // only while the tet across the seam is gone (so a worn pit that reaches the seam has a side
  // there); debris carried through an end passes to the tet across the seam; contact queries also
  // see the mesh's two images at +-shift, so a sphere at one end touches the material at the other
  // end, one contact per patch across the seam as within the mesh. Holes and fragments are still
  // counted on the mesh as cut (a channel along the period is a tunnel). Marks the faces as
  // mark_periodic_cut_faces() does and returns the number paired (0: nothing to join). Removal
  // mode only (collapse moves an end's nodes without their images), before the first update; a
  // rotating wall must turn about an axis along the shift (the caller's check).
  int join_periodic_ends(const Vec3& shift, double tolerance);
  bool periodic_ends_joined() const { return joined_; }
  // Recomputes the exposed surface, components and Euler characteristic from scratch and compares
  // them with the incrementally kept ones; with `embedding`, also checks (CGAL, all pairs
  // pruned by boxes) that the exposed surface does not intersect itself. Returns "" when all
  // agree, else what differs.
  std::string verify(bool embedding = true) const;

 private:
  friend class RemovalStrategy;
  friend class CollapseStrategy;
  static constexpr uint8_t kAnchor = 1, kNowear = 2, kPeriodicCut = 4;
  // 2: the mode's own state after the wall's; 3: cavities, hole numbers and closings;
  // 4: extrapolated debris; 5: hole events say whether they go through the wall; 6: whether the
  // periodic ends were joined (a checkpoint must be resumed by a wall joined alike)
  static constexpr uint32_t kStateVersion = 6;

  // The checkpointed state the modes share, listed once for writing and reading (the mode and the
  // mesh size are written before it, the strategy's own state after it).
  template <class Self, class V>
  static void state_fields(Self& w, V& v) {
    v(w.nodes_, w.vol_, w.alive_, w.debris_, w.dir_, w.face_tri_, w.tri_face_, w.mesh_, w.overfull_, w.queued_);
    v(w.node_live_, w.edge_live_, w.touches_, w.chi_v_, w.chi_e_, w.chi_f_, w.chi_t_, w.components_, w.holes_,
      w.comp_, w.label_live_, w.label_anchor_, w.label_vol0_);
    v(w.total_, w.removed_, w.lost_, w.unwearable_, w.fragment_volume_, w.fragment_debris_);
    v(w.removed_elements_, w.fragment_elements_, w.updates_, w.stale_, w.carry_hits_, w.steps_since_update_);
    v(w.fragments_, w.hole_events_);
    v(w.dead_parent_, w.dead_outside_, w.cavities_, w.hole_serial_, w.open_holes_, w.hole_closings_);
    v(w.extrapolated_);
  }

  // removal cascade and carry rule, shared by both modes (tet_wall.cpp)
  void add_debris(int t, double q, const Vec3& dir_weighted);
  void cascade(std::vector<int>& doomed);
  void carry(int from, double pool, std::vector<int>& queue);
  void book_lost(double q) { lost_.add(q); }
  // topology and fragments (tet_wall_topology.cpp)
  void init_topology();
  void node_labels(int v, std::vector<int>& out) const;  // sorted labels of the live tets at node v
  void touch_pairs(int v, int sign);                     // +-1 for every label pair meeting at v
  int64_t solid_components() const;                      // b0 of X: labels joined by touches
  void kill(int t);                       // alive -> dead: topology counters and labels
  int dead_root(int t);                   // removed-tet regions (cavities): union-find root
  void dead_join(int a, int b);
  int64_t count_holes() const { return solid_components() - (chi_v_ - chi_e_ + chi_f_ - chi_t_) + cavities_; }
  void finalize(double time, const std::vector<int>& doomed);
  void resolve_pieces(int removed, double time);
  void remove_fragment(const std::vector<int>& members, double time);
  void label_add(int label, int64_t n, int64_t anchors, double vol0);
  void update_surface(const std::vector<int>& killed);
  Vec3 centroid(int t) const;
  uint32_t next_epoch();
  bool reaches_opposite_sides(int removed_tet);
  // The mesh's boundary faces as (sorted node triple, face slot), sorted, and a lookup by nodes
  // (-1: not a boundary face): physical groups and periodic images are found by their nodes.
  using BoundaryIndex = std::vector<std::pair<std::array<int, 3>, int>>;
  BoundaryIndex boundary_index() const;
  static int boundary_slot(const BoundaryIndex& index, int a, int b, int c);
  int face_towards(int t, int nb) const;  // local face of t shared with nb
  // Boundary faces (slot a, slot b) whose nodes, moved by +shift, are those of b (within tolerance).
  std::vector<std::pair<int, int>> periodic_face_pairs(const Vec3& shift, double tolerance) const;
  int mark_cut_pairs(const std::vector<std::pair<int, int>>& pairs);   // newly marked slots
  // The tet across local face k of t: its mesh neighbour, or with joined ends the tet across the
  // seam, whose coordinates plus `offset` lie next to t (-1: none).
  struct Across {
    int tet = -1, face = -1;   // the neighbour and its local face towards t
    Vec3 offset = Vec3::Zero();
  };
  Across across(int t, int k) const;
  // Contacts of the sphere (body frame) with the mesh's images at +-shift, reconciled with the
  // direct contacts out[first..) so that the seam is no edge (tet_wall_periodic.cpp).
  void add_image_touches(const Vec3& x, double r, size_t first, std::vector<WallTouch>& out) const;
  bool seam_point_is_covered(const WallTouch& c, int copy, const Vec3& x) const;
  Vec3 into_period(Vec3 p) const;   // a body point moved by a whole shift into the slab of the mesh

  TetWallParams params_;
  std::vector<Vec3> nodes_;
  // The nodes as meshed: collapse mode moves nodes_, and a squeezed face can stand at any angle,
  // but which side of the wall a boundary face is on is a property of the mesh.
  std::vector<Vec3> nodes0_;
  std::vector<Tet> tets_;
  std::vector<std::array<int, 4>> adj_;
  std::vector<double> vol0_, vol_;
  std::vector<uint8_t> alive_, anchored_, face_flags_, pinned_;
  std::vector<double> debris_;
  std::vector<Vec3> dir_;                 // debris-weighted inward contact normal per tet
  std::vector<int> face_tri_, tri_face_;  // face slot <-> exposed triangle id
  TriangleMesh mesh_;
  bool has_anchor_ = false;
  double initial_volume_ = 0.0;

  // debris waiting for the next update: tets whose debris reached their volume
  std::vector<int> overfull_;
  // Ids of the exposed triangles update_surface added, appended only while the strategy asks for
  // them (collapse mode: its clearance cache must forget what a new triangle comes close to).
  bool record_added_triangles_ = false;
  std::vector<int> added_triangles_;
  std::vector<uint8_t> queued_;

  // topology: chi = V - E + F - T over live tets; labels of the face-connected live components and
  // the node-touches between different labels (pair -> number of nodes where both have live tets)
  std::vector<std::array<int, 2>> edges_;
  std::vector<std::array<int, 6>> tet_edges_;
  Incidence node_tets_;
  std::vector<int> node_live_, edge_live_;  // live tets per node / edge
  struct Touch {
    int a, b;       // labels, a < b
    int64_t nodes;  // nodes where both have live tets
  };
  static_assert(sizeof(Touch) == 16, "Touch is written as raw bytes: keep it padding-free");
  std::vector<Touch> touches_;              // sorted by (a, b); usually empty
  int64_t chi_v_ = 0, chi_e_ = 0, chi_f_ = 0, chi_t_ = 0;
  int64_t components_ = 0, holes_ = 0;
  std::vector<int> comp_;
  std::vector<int64_t> label_live_, label_anchor_;
  std::vector<double> label_vol0_;
  // removed tets: union-find of their face-connected regions (-1: live), whether a region reaches
  // the outside (at its root), and the number of regions that do not (b2)
  std::vector<int> dead_parent_;
  std::vector<uint8_t> dead_outside_;
  int64_t cavities_ = 0;
  int32_t hole_serial_ = 0;               // numbers given to holes so far
  std::vector<int32_t> open_holes_;       // numbers of the holes counted now, in opening order

  // per-update scratch (not state)
  std::vector<uint8_t> doomed_;
  std::vector<int> killed_;               // tets killed in this update, in order
  std::vector<uint32_t> visit_epoch_, node_epoch_;
  std::vector<int> visit_group_;
  uint32_t epoch_ = 0;

  // results
  CompensatedSum total_, removed_, lost_, unwearable_, fragment_volume_, fragment_debris_;
  int64_t removed_elements_ = 0, fragment_elements_ = 0, updates_ = 0, stale_ = 0, carry_hits_ = 0;
  int64_t steps_since_update_ = 0;
  double update_time_s_ = 0.0;            // measurement only: not part of the state
  std::vector<TetFragmentEvent> fragments_;
  std::vector<TetHoleEvent> hole_events_;
  std::vector<TetHoleEvent> hole_closings_;

  // joined periodic ends (tet_wall_periodic.cpp; set once when the scene is built, not state)
  bool joined_ = false;
  Vec3 shift_ = Vec3::Zero(), axis_ = Vec3::Zero();   // body frame; axis_ = shift_ / |shift_|
  double seam_lo_ = 0.0, seam_hi_ = 0.0, seam_tolerance_ = 0.0;  // the end planes' positions along axis_
  std::vector<int> partner_;               // per face slot: the paired slot across the seam, or -1
  std::vector<int8_t> seam_side_;          // per paired slot: -1 at the low end, +1 at the high end
  std::vector<int> node_up_, node_down_;   // per node: the node at x + shift / x - shift, or -1

  // service-life extrapolation
  CompensatedSum extrapolated_;
  bool recording_ = false;
  DebrisField field_;
  void book_on_face(int slot, double q, const Vec3& wear_dir);  // deposit()'s booking, shared
  void pass_through_removed(int from, double q, const Vec3& u);

  std::unique_ptr<WearStrategy> strategy_;  // last: it refers to the members above
};

}  // namespace tw
