#include "displacement_solvers.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace tw {

const char* to_string(SolveStatus s) {
  switch (s) {
    case SolveStatus::converged: return "converged";
    case SolveStatus::limit_reached: return "limit_reached";
    case SolveStatus::no_solution: return "no_solution";
    case SolveStatus::step_limited: return "step_limited";
    case SolveStatus::nothing_to_do: return "nothing_to_do";
  }
  return "?";
}

double SolveReport::relative_error() const {
  if (target_m3 == 0.0) return std::abs(swept_signed_m3);
  return std::abs(swept_signed_m3 - target_m3) / std::abs(target_m3);
}

namespace {

void scale_field(const std::vector<int>& moved, std::vector<Vec3>& displacement, double f) {
  for (int v : moved) displacement[v] *= f;
}

}  // namespace

SolveReport DisplacementSolver::solve(const SweptMesh& mesh, const std::vector<int>& moved,
                                      std::vector<Vec3>& displacement, double target_m3) const {
  std::vector<int> incident;
  if (uses_incident_triangles()) incident_triangles(mesh.adjacency, moved, incident);
  return solve(mesh, moved, incident, displacement, target_m3);
}

// ------------------------------------------------------------------------------------------------
// thesis

ThesisSolver::ThesisSolver(ThesisSolverParams p) : p_(p) {
  if (!(p_.tolerance > 0.0)) throw std::invalid_argument("thesis solver: tolerance must be > 0");
  if (p_.max_rescalings < 0) throw std::invalid_argument("thesis solver: max_rescalings must be >= 0");
}

SolveReport ThesisSolver::solve(const SweptMesh& mesh, const std::vector<int>& moved,
                                const std::vector<int>& /*incident*/, std::vector<Vec3>& displacement,
                                double target_m3) const {
  SolveReport r;
  r.target_m3 = target_m3;
  if (moved.empty() || !(target_m3 > 0.0)) {
    scale_field(moved, displacement, 0.0);
    return r;
  }
  // Appendix D.2, unrolled: the recursion with a decremented call budget is this loop. The input
  // field is the debris vectors themselves (thesis section 5.2.1: "an initial value").
  r.scale = 1.0;
  std::vector<int> every;
  if (p_.loop_all_vertices) {
    every.resize(mesh.vertices.size());
    for (size_t i = 0; i < every.size(); ++i) every[i] = static_cast<int>(i);
  }
  sweep_.prepare(mesh.vertices, mesh.triangles, mesh.adjacency, p_.loop_all_vertices ? every : moved,
                 mesh.connectivity_id);
  double volume = 0.0, swept_signed = 0.0;
  for (;;) {
    volume = sweep_.abs_volume(displacement);
    r.triangles_visited += sweep_.tetrahedra();
    ++r.evaluations;
    if (!(volume > 0.0) || !std::isfinite(volume)) {
      // The thesis would multiply by target / 0 here; moving nothing is the only finite answer.
      r.status = SolveStatus::no_solution;
      scale_field(moved, displacement, 0.0);
      r.scale = 0.0;
      volume = 0.0;
      break;
    }
    const double ratio = target_m3 / volume;
    if (std::abs(ratio - 1.0) < p_.tolerance) {
      r.status = SolveStatus::converged;
      break;
    }
    if (r.rescalings >= p_.max_rescalings) {
      // The thesis processes the last field anyway and warns (section 6.1).
      r.status = SolveStatus::limit_reached;
      break;
    }
    scale_field(moved, displacement, ratio);
    r.scale *= ratio;
    ++r.rescalings;
  }
  // The signed report of the field the loop ends with, over the same tetrahedra (it equals the
  // summed-triangle pass to rounding, < 1e-12 relative, see swept_volume.h); the zero field of a
  // failed solve sweeps nothing.
  if (r.status != SolveStatus::no_solution) swept_signed = sweep_.signed_volume(displacement);
  r.matched_m3 = volume;
  r.swept_signed_m3 = swept_signed;
  return r;
}

// ------------------------------------------------------------------------------------------------
// exact

namespace {

// Positive real roots of a s^2 + b s + c = 0, ascending (numerically stable form, Press et al.,
// Numerical Recipes 3rd ed., eq. 5.6.4-5.6.5).
std::vector<double> positive_quadratic_roots(double a, double b, double c) {
  std::vector<double> out;
  auto keep = [&](double x) {
    if (std::isfinite(x) && x > 0.0) out.push_back(x);
  };
  if (a == 0.0) {
    if (b != 0.0) keep(-c / b);
  } else {
    const double disc = b * b - 4.0 * a * c;
    if (disc >= 0.0) {
      const double q = -0.5 * (b + std::copysign(std::sqrt(disc), b));
      if (q != 0.0) {
        keep(q / a);
        keep(c / q);
      } else {
        keep(0.0);  // b = c = 0: double root at 0, not positive
      }
    }
  }
  std::sort(out.begin(), out.end());
  out.erase(std::unique(out.begin(), out.end()), out.end());
  return out;
}

}  // namespace

CubicRoot smallest_positive_root(const SweptCubic& v, double target, double tol) {
  CubicRoot res;
  if (!(target > 0.0)) return res;
  auto f = [&](double s) { return v(s) - target; };
  // Only the branch on which V rises from V(0) = 0 counts: scaling the field up from zero, the
  // swept volume first reaches the target there. A root past a local maximum of V belongs to a
  // field that has begun to fold the surface back (V decreasing while the vertices move on), and
  // a field whose V falls from 0 points out of the wall; neither is a wear step.
  const double low = v.c1 != 0.0 ? v.c1 : (v.c2 != 0.0 ? v.c2 : v.c3);  // sign of V near 0+
  if (!(low > 0.0)) return res;                                        // s = 0: do not move
  // V is monotone between consecutive critical points (roots of V'). Walk them in order: a sign
  // change of f brackets the root; a local maximum below the target ends the rising branch.
  const std::vector<double> crit = positive_quadratic_roots(3.0 * v.c3, 2.0 * v.c2, v.c1);
  double lo = 0.0, hi = std::numeric_limits<double>::quiet_NaN();
  for (double b : crit) {
    if (f(b) >= 0.0) {
      hi = b;
      break;
    }
    const double curvature = 2.0 * v.c2 + 6.0 * v.c3 * b;  // V''(b)
    if (curvature < 0.0) {
      res.s = b;  // the best this field can do: the top of its rising branch
      return res;
    }
    lo = b;  // an inflection with V' = 0: V keeps rising
  }
  if (std::isnan(hi)) {
    // Past the last critical point V rises without bound (it rose into this piece and has no
    // maximum in it). First guess: the smallest single-term estimate (T / c_k)^(1/k) over positive
    // terms, then doubling.
    double h = std::numeric_limits<double>::infinity();
    if (v.c1 > 0.0) h = std::min(h, target / v.c1);
    if (v.c2 > 0.0) h = std::min(h, std::sqrt(target / v.c2));
    if (v.c3 > 0.0) h = std::min(h, std::cbrt(target / v.c3));
    if (!std::isfinite(h) || !(h > 0.0)) h = 1.0;
    h = std::max(h, 2.0 * lo);
    for (int k = 0; k < 4200 && std::isfinite(h); ++k, h *= 2.0) {
      if (f(h) >= -tol * target) {
        hi = h;
        break;
      }
      lo = h;
    }
    if (std::isnan(hi)) return res;  // overflow before reaching the target (absurd scales)
  }
  // Safeguarded Newton in [lo, hi] where f(lo) < 0 <= f(hi) and V is non-decreasing.
  double s = (v.c1 > 0.0 && target / v.c1 > lo && target / v.c1 < hi) ? target / v.c1 : 0.5 * (lo + hi);
  const double abs_tol = tol * target;
  double best_s = hi, best_f = std::abs(f(hi));
  for (int it = 0; it < 400; ++it) {
    ++res.iterations;
    const double fs = f(s);
    if (std::abs(fs) < best_f) best_f = std::abs(fs), best_s = s;
    if (std::abs(fs) <= abs_tol) break;
    if (fs < 0.0) lo = s; else hi = s;
    const double dv = v.derivative(s);
    double next;
    // A Newton step only where it provably lands inside the (closed) bracket: |fs| <= dv (hi - lo)
    // with dv > 0, so the quotient is finite and no vanishing derivative is divided by.
    if (dv > 0.0 && std::abs(fs) <= dv * (hi - lo)) {
      next = s - fs / dv;
      if (!(next >= lo && next <= hi)) next = 0.5 * (lo + hi);
    } else {
      next = 0.5 * (lo + hi);
    }
    if (next == s) break;  // no representable progress: s is the root to double precision
    s = next;
  }
  res.found = true;
  res.s = best_s;
  return res;
}

namespace {

double shortest_edge2(const SweptMesh& mesh, int v) {
  return tw::shortest_edge2(mesh.vertices, mesh.triangles, mesh.adjacency, v);
}

// The largest s with |s d_v| <= shortest edge at v, over the moved vertices (infinite if none moves).
double max_scale_by_edges(const SweptMesh& mesh, const std::vector<int>& moved, const std::vector<Vec3>& d,
                          int64_t* triangles_visited) {
  double s_max = std::numeric_limits<double>::infinity();
  for (int v : moved) {
    const double len = d[v].norm();
    if (!(len > 0.0)) continue;
    s_max = std::min(s_max, std::sqrt(shortest_edge2(mesh, v)) / len);
    *triangles_visited += mesh.adjacency.count(v);
  }
  return s_max;
}

}  // namespace

// Might the scale s move some vertex v farther than its shortest edge, s |d_v| > edge_v? No when
// s^2 |d_v|^2 <= edge_v^2 (1 - 1e-10) for every v: then s falls short of max_scale_by_edges's value
// by far more than the rounding of its roots and quotients, so that test (the exact one, with a
// root and a division per vertex) would not limit s either. Squares only: the common answer costs
// neither.
//
// edge_v^2 is first replaced by a lower bound, (e - 2 t)^2 (1 - 1e-9) from the edge e measured at an
// earlier call and the travel t since (both ends of an edge moved at most t, which allows for the
// rounding of the travel's sum), used while t < e / 4: the factor then covers the rounding of e,
// t, the difference and the squares (relative 1e-15 at most). Where the test passes with the
// bound, it passes with edge_v^2, so the answer is the same. Only where it does not is the
// vertex's fan measured, and the measure kept. Its visits are not counted in triangles_visited:
// which fans it measures depends on the history of the solver (a resumed run measures afresh),
// the answer does not.
bool ExactSolver::may_exceed_edges(const SweptMesh& mesh, const std::vector<int>& moved, const std::vector<Vec3>& d,
                                   double s) const {
  const bool bounds = mesh.connectivity_id != 0 && mesh.records;
  const double travel = bounds ? mesh.records->vertex_travel_m() : 0.0;
  const int64_t moves = bounds ? mesh.records->vertex_moves() : 0;
  if (bounds && (edge_connectivity_ != mesh.connectivity_id || edge_m_.size() != mesh.vertices.size())) {
    edge_connectivity_ = mesh.connectivity_id;
    edge_m_.assign(mesh.vertices.size(), 0.0);
    edge_travel_m_.assign(mesh.vertices.size(), -1.0);
    edge_moves_.assign(mesh.vertices.size(), 0);
  }
  const double half_ulp = 0.5 * std::numeric_limits<double>::epsilon() * travel;  // of any sum so far
  const double s2 = s * s;
  for (int v : moved) {
    const double len2 = d[v].squaredNorm();
    if (!(len2 > 0.0)) continue;
    if (bounds && edge_travel_m_[v] >= 0.0 && edge_travel_m_[v] <= travel && edge_moves_[v] <= moves) {
      const double since = (travel - edge_travel_m_[v]) + double(moves - edge_moves_[v]) * half_ulp;
      const double lower = edge_m_[v] - 2.0 * since;
      if (since < 0.25 * edge_m_[v] && s2 * len2 <= lower * lower * (1.0 - 1e-9) * (1.0 - 1e-10)) continue;
    }
    const double edge2 = shortest_edge2(mesh, v);
    if (bounds) edge_m_[v] = std::sqrt(edge2), edge_travel_m_[v] = travel, edge_moves_[v] = moves;
    if (!(s2 * len2 <= edge2 * (1.0 - 1e-10))) return true;
  }
  return false;
}

ExactSolver::ExactSolver(ExactSolverParams p) : p_(p) {
  if (!(p_.relative_tolerance > 0.0)) throw std::invalid_argument("exact solver: relative_tolerance must be > 0");
  if (!(p_.max_move_edge_fraction >= 0.0))
    throw std::invalid_argument("exact solver: max_move_edge_fraction must be >= 0 (0: no limit)");
}

SolveReport ExactSolver::solve(const SweptMesh& mesh, const std::vector<int>& moved,
                               const std::vector<int>& incident, std::vector<Vec3>& displacement,
                               double target_m3) const {
  SolveReport r;
  r.target_m3 = target_m3;
  if (moved.empty() || !(target_m3 > 0.0)) {
    scale_field(moved, displacement, 0.0);
    return r;
  }
  const SweptCubic cubic = mesh.records
                               ? swept_volume_cubic(*mesh.records, displacement, incident, &r.triangles_visited)
                               : swept_volume_cubic(mesh.vertices, mesh.triangles, displacement, incident,
                                                    &r.triangles_visited);
  ++r.evaluations;
  // The root is found to a tighter tolerance than asked, so that the report (the cubic at the
  // scale applied) matches the target to the asked tolerance with room for rounding.
  const CubicRoot root = smallest_positive_root(cubic, target_m3, 1e-3 * p_.relative_tolerance);
  r.rescalings = root.iterations;
  double s = root.s;
  bool limited = false;
  if (p_.max_move_edge_fraction > 0.0 && s > 0.0 &&
      may_exceed_edges(mesh, moved, displacement, s / p_.max_move_edge_fraction)) {
    const double s_max = p_.max_move_edge_fraction * max_scale_by_edges(mesh, moved, displacement, &r.triangles_visited);
    if (s > s_max) s = s_max, limited = true;
  }
  r.scale = s;
  scale_field(moved, displacement, s);
  // V(s) is the summed signed tetrahedra of the field s d exactly (degree 3 in s, swept_volume.h):
  // a second pass over the triangles would only round differently (tests check the two agree to
  // 1e-12 relative), and it cost as much as building the cubic.
  r.swept_signed_m3 = cubic(s);
  r.matched_m3 = r.swept_signed_m3;
  if (limited)
    r.status = SolveStatus::step_limited;
  else
    r.status = (root.found && r.relative_error() <= p_.relative_tolerance) ? SolveStatus::converged
                                                                            : SolveStatus::no_solution;
  return r;
}

// ------------------------------------------------------------------------------------------------

std::vector<std::string> displacement_solver_names() { return {"thesis", "exact"}; }

std::unique_ptr<DisplacementSolver> make_displacement_solver(const std::string& name,
                                                             const ThesisSolverParams& thesis,
                                                             const ExactSolverParams& exact) {
  if (name == "thesis") return std::make_unique<ThesisSolver>(thesis);
  if (name == "exact") return std::make_unique<ExactSolver>(exact);
  throw std::invalid_argument("unknown displacement solver '" + name + "': expected 'thesis' or 'exact'");
}

}  // namespace tw
