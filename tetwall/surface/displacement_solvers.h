#pragma once
// Solvers that scale a per-vertex displacement field so the swept volume (swept_volume.h) matches a
// target volume: the wear of one geometry update. A small registry keyed by name:
//   "thesis"  the thesis's procedure as written (appendix D.2): absolute tetrahedron volumes with
//             vertices moved one by one, rescale by target / actual, stop when the ratio is within
//             a tolerance (1e-6) of 1 or after a maximum number of rescalings (15); reaching the
//             limit is a failure, counted like the thesis's warnings (section 6.2).
//   "exact"   signed volumes make the swept volume of the field scaled by s a cubic in s
//             (SweptCubic); its coefficients are expanded analytically and the smallest positive
//             root of V(s) = target is found in a bracket on which V is monotone, with Newton
//             steps that are used only when they stay inside the bracket (bisection otherwise).
// Both touch only the moved vertices and the triangles incident to them.
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "swept_volume.h"

namespace tw {

// The mesh a solver works on (body frame, see swept_volume.h for the array conventions).
struct SweptMesh {
  const std::vector<Vec3>& vertices;
  const std::vector<Vec3i>& triangles;
  const VertexTriangles& adjacency;
  // Non-zero: a promise that every mesh passed with this id has these triangles and adjacency (a
  // wall of fixed connectivity), so a solver may reuse what it derived from them for the same moved
  // set. 0: no promise.
  uint64_t connectivity_id = 0;
  // The wall's contact mesh, when its records hold these vertices' positions for these triangles
  // (TriangleMesh::corners, corner_ids) and every move of them went through it: sums over
  // triangles read the corners there, and with a connectivity id a solver may keep per-vertex
  // lengths and bound their change by its vertex travel (between two calls no vertex moved farther
  // than the difference in vertex_travel_m plus half an ulp of it per vertex_moves in between).
  // Null: the arrays alone.
  const TriangleMesh* records = nullptr;
};

enum class SolveStatus {
  converged,      // the solver's own measure matches the target within its tolerance
  limit_reached,  // thesis: stopped at the maximum number of rescalings (the thesis's warning)
  no_solution,    // no scale of the field reaches the target (exact: no root on the rising
                  // branch; thesis: the measured volume is zero or not finite, where the thesis
                  // would divide by 0)
  step_limited,   // exact: the root would move a vertex farther than its shortest incident edge
                  // (the surface would fold); the field is applied only up to that limit
  nothing_to_do,  // zero target or no vertex moves
};
const char* to_string(SolveStatus s);

struct SolveReport {
  SolveStatus status = SolveStatus::nothing_to_do;
  int evaluations = 0;          // volume evaluations ("function calls", thesis Fig. 6.3)
  int rescalings = 0;           // thesis: recursive calls made; exact: root-finding iterations
  double scale = 0.0;           // factor the input field was multiplied by in total
  double target_m3 = 0.0;
  double matched_m3 = 0.0;      // the solver's own measure at the end (thesis: absolute volumes)
  double swept_signed_m3 = 0.0; // signed swept volume of the final field: summed tetrahedra
                                // (thesis), its cubic at the final scale (exact; equal to rounding)
  int64_t triangles_visited = 0;// triangle visits, all evaluations together (locality check; the
                                // exact solver's check of its edge limit is not counted)
  bool failed() const {
    return status == SolveStatus::limit_reached || status == SolveStatus::no_solution ||
           status == SolveStatus::step_limited;
  }
  // |signed swept - target| / target: the volume the wall really lost against the debris.
  double relative_error() const;
};

class DisplacementSolver {
 public:
  virtual ~DisplacementSolver() = default;
  virtual std::string name() const = 0;
  // Scales displacement[v] for every v in `moved` (unique, ascending where moved_ascending() says
  // so; every vertex with a non-zero displacement must be listed) so the swept volume equals
  // target_m3. Entries not in `moved` are neither read beyond being zero nor written. `incident`: the triangles incident to `moved`, each
  // once, ascending (incident_triangles()); signed volumes are summed in that order. A caller that
  // updates every step builds it once and uses it for its other work on the same set.
  virtual SolveReport solve(const SweptMesh& mesh, const std::vector<int>& moved, const std::vector<int>& incident,
                            std::vector<Vec3>& displacement, double target_m3) const = 0;
  // false: solve() ignores `incident` (the caller may pass an empty list and save building it).
  virtual bool uses_incident_triangles() const { return true; }
  // false: the order of `moved` changes nothing the solver computes (the caller may skip sorting it).
  virtual bool moved_ascending() const { return true; }
  // The same, building `incident` here (tests, one-off calls).
  SolveReport solve(const SweptMesh& mesh, const std::vector<int>& moved, std::vector<Vec3>& displacement,
                    double target_m3) const;
};

struct ThesisSolverParams {
  double tolerance = 1e-6;   // |target / volume - 1| below this stops (thesis appendix D.2)
  int max_rescalings = 15;   // recursive calls allowed (thesis default); Fig. 6.3 used 10,000
  // Listing D.2 visits every vertex of the mesh. A vertex that does not move adds the tetrahedron
  // of its triangle and one of its own corners: zero, except for rounding, which the absolute value
  // turns into a small positive bias. false (default): visit the moved vertices only, O(moved);
  // true: every vertex, O(mesh), reproducing the thesis's sums bit for bit.
  bool loop_all_vertices = false;
};

class ThesisSolver final : public DisplacementSolver {
 public:
  explicit ThesisSolver(ThesisSolverParams p = {});
  std::string name() const override { return "thesis"; }
  // The signed report is summed over the thesis's own tetrahedra (ThesisSweep::signed_volume).
  bool uses_incident_triangles() const override { return false; }
  using DisplacementSolver::solve;
  SolveReport solve(const SweptMesh& mesh, const std::vector<int>& moved, const std::vector<int>& incident,
                    std::vector<Vec3>& displacement, double target_m3) const override;
  const ThesisSolverParams& params() const { return p_; }

 private:
  ThesisSolverParams p_;
  // The tetrahedra of the solve in progress (buffers kept between solves: a wall updating every
  // step allocates nothing). A solver serves one solve at a time; every wall owns its own.
  mutable ThesisSweep sweep_;
};

struct ExactSolverParams {
  double relative_tolerance = 1e-9;  // |V(s) - target| <= this * target, checked on summed tetrahedra
  // No vertex moves farther in one update than this fraction of its shortest incident edge: beyond
  // it triangles invert and the cubic's root no longer describes wear (0 disables the limit).
  double max_move_edge_fraction = 1.0;
};

class ExactSolver final : public DisplacementSolver {
 public:
  explicit ExactSolver(ExactSolverParams p = {});
  std::string name() const override { return "exact"; }
  // It sums over `incident` (ascending); over `moved` it only scales and takes a minimum.
  bool moved_ascending() const override { return false; }
  using DisplacementSolver::solve;
  SolveReport solve(const SweptMesh& mesh, const std::vector<int>& moved, const std::vector<int>& incident,
                    std::vector<Vec3>& displacement, double target_m3) const override;
  const ExactSolverParams& params() const { return p_; }

 private:
  // Might the scale s move some vertex farther than max_move_edge_fraction of its shortest edge?
  bool may_exceed_edges(const SweptMesh& mesh, const std::vector<int>& moved, const std::vector<Vec3>& d,
                        double s) const;
  ExactSolverParams p_;
  // Per vertex, its shortest incident edge when last measured and the mesh's vertex travel and
  // moves then (travel negative: not measured), for meshes of one connectivity id: the edge limit
  // rarely binds, and a bound from the travel since (each end moved at most that far) answers most
  // checks without visiting the vertex's triangles. A solver serves one wall at a time (each wall
  // owns its own).
  mutable uint64_t edge_connectivity_ = 0;
  mutable std::vector<double> edge_m_, edge_travel_m_;
  mutable std::vector<int64_t> edge_moves_;
};

// Result of the scalar root search, exposed for tests.
struct CubicRoot {
  bool found = false;
  double s = 0.0;        // the root, or when none exists the best scale (largest V on s > 0, or 0)
  int iterations = 0;
};
// Smallest s > 0 with v(s) = target (target > 0) on the branch where v rises from v(0) = 0, to
// |v(s) - target| <= tol * target or the limit of double precision. Not found when v falls from 0
// (s = 0) or peaks below the target (s = the peak). Never divides by a vanishing derivative.
CubicRoot smallest_positive_root(const SweptCubic& v, double target, double tol);

// Registry: "thesis" or "exact"; throws std::invalid_argument naming the choices.
std::unique_ptr<DisplacementSolver> make_displacement_solver(const std::string& name,
                                                             const ThesisSolverParams& thesis = {},
                                                             const ExactSolverParams& exact = {});
std::vector<std::string> displacement_solver_names();

}  // namespace tw
