#pragma once
// The triangle-surface wear wall: the thesis's baseline (chapter 5, appendix D.2). A triangle mesh
// whose vertices move into the wall as debris accumulates:
//   deposit   each contact's debris Q times the inward normal is shared among the touched
//             triangle's three vertices by the barycentric weights of the contact point
//             (thesis section 5.2.1);
//   end_step  every update_interval_steps steps the touched vertices (and their periodic
//             companions, which receive the summed displacement, thesis Listing D.4) move so the
//             swept volume equals the debris gathered since the last update (thesis section 5.2.2),
//             using a DisplacementSolver ("thesis" or "exact").
// Only the touched vertices and their incident triangles are visited by an update.
//
// Frames: the mesh is in the wall's body frame; touches() and surface() are in the world frame.
// deposit() is called serially (after the force loop), touches() concurrently.
#include <cstdint>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "core/triangle_mesh.h"
#include "core/wall.h"
#include "displacement_solvers.h"
#include "swept_volume.h"

namespace tw {

struct SurfaceWallParams {
  int update_interval_steps = 1;     // geometry update every N steps (thesis: every step)
  std::string solver = "thesis";     // "thesis" | "exact"
  ThesisSolverParams thesis;         // tolerance 1e-6, 15 rescalings
  ExactSolverParams exact;           // relative tolerance 1e-9
};

struct SurfaceWallStats {
  double debris_received_m3 = 0.0;   // summed over all deposits
  double debris_extrapolated_m3 = 0.0;  // booked by service-life jumps (not in debris_received_m3)
  double debris_pending_m3 = 0.0;    // received since the last update, not yet applied
  double swept_applied_m3 = 0.0;     // signed swept volume of all applied updates (summed tets)
  double target_applied_m3 = 0.0;    // debris handed to the solver by all updates
  double abs_error_m3 = 0.0;         // sum over updates of |swept - target|
  double last_relative_error = 0.0;  // |swept - target| / target of the last update
  double max_relative_error = 0.0;   // over all updates
  int64_t updates = 0;               // updates that moved vertices (or tried to)
  int64_t solver_failures = 0;       // thesis: limit reached (its warning); any: no solution
  int64_t evaluations = 0;           // volume evaluations, all updates
  int64_t rescalings = 0;            // thesis recursive calls / exact root iterations, all updates
  int64_t triangles_visited_last = 0;// triangle visits of the last update (locality check)
  int64_t triangles_visited = 0;     // all updates
  int64_t vertices_moved_last = 0;
};

// One entry per failed update, for "failures per time bin" (thesis Fig. 6.5).
struct SurfaceWallFailure {
  double time_s = 0.0;
  int64_t step = 0;
  int evaluations = 0;
  double relative_error = 0.0;
  int status = 0;  // SolveStatus as int
};

class SurfaceWall final : public Wall {
 public:
  // vertices #V x 3 (body frame, m), triangles #T x 3 with outward normal (b - a) x (c - a).
  // Throws std::invalid_argument on bad indices, degenerate triangles or bad parameters.
  SurfaceWall(std::vector<Vec3> vertices, std::vector<Vec3i> triangles, SurfaceWallParams params = {});

  // --- periodic companions (thesis Listing D.4) ---------------------------------------------------
  // Pairs of vertices that are the same point across a periodic boundary. Pairs sharing a vertex
  // form one group (e.g. the four corners of a doubly periodic plate); every member of a group
  // moves by the sum of the group's displacements, summed once per update.
  void set_periodic_companions(const std::vector<std::pair<int, int>>& pairs);
  // Adds the pairs found by matching positions: x_b = x_a + shift_m within tolerance_m (body
  // frame: a world period vector turned into it when the wall keeps its placement rotation).
  // Returns the number of pairs added.
  int find_periodic_companions(const Vec3& shift_m, double tolerance_m);
  // The same for the period along body-frame axis 0, 1 or 2.
  int find_periodic_companions(int axis, double period_m, double tolerance_m);
  const std::vector<std::pair<int, int>>& periodic_companions() const { return pairs_; }

  // --- Wall ---------------------------------------------------------------------------------------
  std::string kind() const override { return "surface"; }
  void touches_after(const Vec3& x, double r, int64_t previous, std::vector<WallTouch>& out) const override;
  double contact_cost() const override { return mesh_.contact_cost(); }
  bool has_reach_test() const override { return true; }
  bool may_reach(const Vec3& x, double reach) const override { return mesh_.may_reach(pose_.to_body(x), reach); }
  double extent_about(const Vec3& centre) const override { return mesh_.extent_about(centre); }
  // Fixed connectivity: vertex moves are the only change.
  uint64_t mark_surface() override { return mesh_.start_window(); }
  SurfaceChange surface_change(uint64_t since) const override { return {mesh_.travel_since(since), 0}; }
  bool wearable() const override { return true; }
  void deposit(const WallContactRecord& c, double debris_m3) override;
  void end_step(double t, int64_t step) override;
  void surface(std::vector<Vec3>& vertices, std::vector<Eigen::Vector3i>& triangles) const override;
  // Per live triangle, in surface() order: debris_m3 (received), depth_m (mean of its vertices').
  std::vector<WallField> surface_fields() const override;
  void save_state(StateWriter& w) const override;
  void load_state(StateReader& r) override;

  // Moves the vertices now for the debris pending (end_step calls it on its schedule).
  void update(double t, int64_t step);

  // --- service-life extrapolation (surface_wall_extrapolation.cpp) ------------------------------
  // The debris field: per vertex, the debris volume share and the debris vector (volume times the
  // inward contact normal, shared by barycentric weight as deposit() shares it) that contacts gave
  // it since the last take. Kept only while recording is on (off by default: no cost otherwise);
  // not checkpointed (the extrapolating runner takes it at window boundaries, checkpoints at jumps).
  struct DebrisField {
    std::vector<double> volume_m3;
    std::vector<Vec3> vector_m3;
  };
  void record_debris_field(bool on);
  bool records_debris_field() const { return recording_; }
  DebrisField take_debris_field();
  // Adds the field (already scaled to the jump) to the pending debris and moves the vertices in
  // sub-updates small enough that no vertex moves more than kSubUpdateFraction of its shortest
  // edge in one of them (the no-fold rule: a vertex that overtakes its neighbours turns triangles
  // over). Returns the number of sub-updates. Throws std::invalid_argument on negative or
  // non-finite volumes, or when more than kMaxSubUpdates would be needed.
  int extrapolate(const DebrisField& jump, double time, int64_t step);
  static constexpr double kSubUpdateFraction = 0.1;
  static constexpr int kMaxSubUpdates = 100000;
  // The largest factor s for which the field times s moves no vertex further than `fraction` of
  // min(its shortest edge, length_cap_m) (advance = |debris vector| / vertex area, a third of the
  // incident triangles' area). Infinite when the field is empty.
  double extrapolation_scale_limit(const DebrisField& rate, double fraction, double length_cap_m) const;
  // Per vertex, fraction x min(shortest edge, length_cap_m) x vertex area: the |debris vector| that
  // would move it by exactly that length, for every vertex that extrapolation_scale_limit() bounds
  // (a debris vector and a positive area); 0 elsewhere. extrapolation_scale_limit() = min over
  // those vertices of allowed / |vector_m3|; a region's mean advance is bounded by
  // sum(allowed) / sum(|vector_m3|) there (tetwear's cell bound).
  std::vector<double> extrapolation_allowed_volumes(const DebrisField& rate, double fraction,
                                                    double length_cap_m) const;

  // --- results ------------------------------------------------------------------------------------
  const SurfaceWallParams& params() const { return params_; }
  const SurfaceWallStats& stats() const { return stats_; }
  const std::vector<SurfaceWallFailure>& failures() const { return failures_; }
  // histogram[k] = number of updates that needed k volume evaluations (thesis Fig. 6.3 in a run).
  const std::vector<int64_t>& evaluation_histogram() const { return eval_hist_; }
  const SolveReport& last_report() const { return last_report_; }
  const TriangleMesh& mesh() const { return mesh_; }
  const std::vector<Vec3i>& triangles() const { return triangles_; }
  // Body-frame positions: now and at construction (for worn profiles along a section).
  const std::vector<Vec3>& vertices() const { return mesh_.vertices(); }
  const std::vector<Vec3>& original_vertices() const { return original_; }
  // Per vertex: -offset . n0 with offset = accumulated displacement (current = original + offset
  // to one rounding) and n0 the original area-weighted unit vertex normal; > 0 where worn.
  std::vector<double> vertex_depth_m() const;
  const std::vector<double>& triangle_debris_m3() const { return triangle_debris_; }
  const std::vector<Vec3>& vertex_offsets() const { return offset_; }
  // Signed swept volume between the original surface and the current one (from the accumulated
  // offsets, vertices moved one by one): the volume the wall has lost. O(#T); for output.
  double removed_volume_m3() const;
  // Triangles whose normal now points against their original normal: the surface folded there
  // (vertices moved farther than their edges in one update) and its contacts are wrong. Degenerate
  // triangles (zero area now or at the start) are not counted. O(#T); the run's guard asks it.
  int64_t turned_over_triangles() const;

 private:
  void add_pending(int v, const Vec3& d);

  SurfaceWallParams params_;
  std::unique_ptr<DisplacementSolver> solver_;
  TriangleMesh mesh_;
  std::vector<Vec3i> triangles_;          // fixed connectivity (the surface wall never remeshes)
  std::vector<Vec3> original_;            // positions at construction
  std::vector<Vec3> vertex_normal0_;      // original unit vertex normals
  VertexTriangles adjacency_;
  uint64_t connectivity_id_;              // unique per wall (SweptMesh::connectivity_id)

  std::vector<std::pair<int, int>> pairs_;
  std::vector<int> group_of_;             // vertex -> companion group id, -1 when none
  std::vector<std::vector<int>> groups_;  // members, ascending

  // Pending debris vectors (m^3 along the inward normal), dense but touched sparsely.
  std::vector<Vec3> pending_;
  std::vector<uint8_t> touched_flag_;
  std::vector<int> touched_;
  std::vector<Vec3> scratch_;             // solver field, zero outside the moved set
  std::vector<Vec3> offset_;              // accumulated displacement: position = original + offset
  // update()'s buffers, kept between calls (no meaning between them): the moved set, its companion
  // groups, the triangles incident to it (built once per update, deduplicated with a mark per
  // triangle, ascending when the solver sums over them), and the batched vertex move.
  std::vector<int> moved_;
  std::vector<int> moved_groups_;
  std::vector<int> incident_;
  IdMarks triangle_mark_;                 // all clear between calls
  IdMarks vertex_mark_;                   // all clear between calls (sort_unique of the moved set)
  std::vector<int> move_ids_;
  std::vector<Vec3> move_to_;

  std::vector<double> triangle_debris_;
  int steps_since_update_ = 0;
  bool recording_ = false;
  DebrisField field_;
  // Per vertex: a third of the incident triangles' area and the shortest incident edge, now.
  void vertex_sizes(const std::vector<int>& vertices, std::vector<double>& area, std::vector<double>& edge) const;
  SurfaceWallStats stats_;
  std::vector<SurfaceWallFailure> failures_;
  std::vector<int64_t> eval_hist_;
  SolveReport last_report_;
};

}  // namespace tw
