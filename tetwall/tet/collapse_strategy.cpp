// Collapse mode: instead of removing whole tets, the exposed nodes of the touched faces move inward
// so that the volume the solid loses equals the debris; tets that degenerate are removed.
//
// Deferred moves (collapse_move_fraction f, default 1e-3; f = 0 moves at every update). A
// face's debris waits ("pending", held in the balance) until some face's pending debris reaches f
// of its element's original volume; the next update then moves all pending debris, and an update
// where no face has ripened is skipped in O(1), as removal mode's idle updates are. Why: the cost
// of a move (cubics over the tets around the moved nodes, validity checks around them) hardly
// depends on how much debris it carries, so moving every touched face at every update made
// collapse mode cost 6-18x removal at the thesis's wear rate, where each step's debris is tiny.
// All pending faces move together, not only the ripe ones: a face moved alone sinks its nodes into
// a spike among still neighbours, and on the thin plate such moves delayed the breakthrough and
// left loops that opened and closed as holes. The default 1e-3 makes the thesis's slow wear cost
// what removal does while the surface lags the debris by a thousandth of an element; where an
// update carries more (fast wear) every update moves, as at 0. Sub-iterations go on while some
// face is ripe (update()). The surface lags the debris by less than f of an element per face
// (removal mode lags by up to one element).
//
// One move per sub-iteration:
//  1. Displacement field. A face f with pending debris q_f and outward unit normal n_f asks each of
//     its three nodes for q_f / 3 along -n_f; a node's displacement is what it is asked for divided
//     by its share of the exposed area, sum_g A_g / 3 (so a uniform depth h over a flat patch moves
//     every node by h). Nodes on anchor or nowear faces never move.
//  2. Exact volume match. With all displacements scaled by s, every tet volume is a cubic in s
//     (a determinant of three vectors linear in s), so the live volume change dL(s) is an exact
//     cubic; s* is its first root of dL(s) = -Q, Q the pending debris. (The thesis iterates a
//     rescaling instead, appendix D.2; the cubic is exact to rounding.)
//  3. Degeneracy cut and clamp. No tet may pass below collapse_min_volume_fraction of its original
//     volume: the moved nodes of each tet that would reach it before s move only as far as that tet
//     allows (its first root, again a cubic's) and are held still for the rest of the update (3a
//     in update()); s itself is cut only where the field so cut still reaches a limit. Tets at the limit after
//     the move are removed, their remaining volume booked as removed: it is paid from the debris
//     they carry, and what that cannot pay is a debt the next debris repays (never more than one
//     tet's remaining volume per degenerate tet). Their leftover debris carries behind them as in
//     removal mode, onto the faces they uncover.
//  3b. Travel budget. No node travels more than kMaxTravelPerUpdate of its element size in one
//     update: the nodes a move would take past their budget move only to it (the field so cut gets
//     its cubics and clamp again), all in the same pass, and are held still for the rest of the
//     update (their faces' debris moves the other nodes, or wears by removal when none is left
//     free). Cutting the whole move's scale at the first such node instead took one pass per node
//     under fast wear.
//  4. Validity (check_move; predicates in validity_checks.cpp: plain doubles where their rounding
//     cannot change the answer, CGAL's exact predicates otherwise): the move must lose volume
//     (the cubic at s below zero), every changed tet keeps a positive orientation (the clamp
//     ensures it; the exact test guards against rounding: such a move is halved), and no moved
//     exposed triangle intersects another moved one or an unmoved exposed triangle near it (the
//     surface's grid, queried per moved triangle: only the moved nodes' star is looked at; a
//     triangle whose cached clearance outlasts the surface's travel meets none and is not tested,
//     see check_move). A move
//     that would make the surface pass through itself -- a pit bottom reaching a face uncovered
//     below it, the material between already gone -- is not made: the moved nodes of the
//     intersecting triangles are held still for the rest of the update and the move is recomputed
//     without them, at most twice; after that, and for a move that would not lose volume, the
//     pending debris wears by whole-element removal this update (the removal-mode accumulator,
//     cascade and carry rule, with its lost-debris booking where nothing is behind). Debris on a
//     face none of whose nodes may move wears by removal of its tet in the same way.
// Sub-iterations repeat while some face is ripe and the previous move was cut, clamped or short of
// its debris, at most 64 per update; what remains stays pending (held) for the next update.
#include <algorithm>
#include <cmath>
#include <limits>

#include "clearance.h"
#include "edge_turns.h"
#include "core/sort_unique.h"
#include "collapse_strategy.h"
#include "tet_wall.h"
#include "validity_checks.h"

namespace tw {

namespace {

constexpr int kMaxSubIterations = 64;
constexpr int kMaxIntersectionRetries = 2;
constexpr int kMaxHalvings = 8;
constexpr double kScaleCap = 4.0;  // never move more than 4x the first-order displacement
// No node travels more than this fraction of its element size (the smallest cbrt(6 V0) of the tets
// at it) in one update. Why: a face's displacement is its debris over its nodes' share of exposed
// area, so debris left on a sliver (a face squeezed small by earlier moves, or one that received
// carried debris) asks its nodes for a depth far above the face's ripe depth; on the 2 mm strip at
// f = 0.25 such batches moved nodes 1.4-2.7 mm, and a flank face swung up into the sphere and threw
// it off (docs/collapse_mode.md, "Node travel per update").
constexpr double kMaxTravelPerUpdate = 0.25;
// Debris below this fraction of its face's element volume does not make a move (at f = 0 too): a
// tet's volume is known to about 1e-16 of itself, so a move of 1e-24 m^3 on a 1e-9 m^3 element
// (the rounding residue a matched move leaves) realises nothing, keeps its debris pending, and was
// made again at every update and in up to 64 sub-iterations of each, every one with a full
// validity check: on the a = 200 thin plate 4.4 moves per step, most of them of such residue
// (docs/collapse_mode.md, "Cost and accuracy on the current code"). The surface lags the debris by
// at most this fraction of an element per face.
constexpr double kResolvableFraction = 1e-9;
// check_move tests a changed tet's orientation exactly only below this fraction of its original
// volume (orientations_hold).
constexpr double kExactOrientationBelow = 1e-3;

double cubic(const double c[4], double s) { return c[0] + s * (c[1] + s * (c[2] + s * c[3])); }

// Smallest root of c0 + c1 s + c2 s^2 + c3 s^3 in (0, hi], given c0 > 0; +inf when there is none.
// The cubic is monotone between its critical points, so the first interval whose end is <= 0
// holds the root, found by bisection to full precision.
double first_root(const double c[4], double hi) {
  if (!(c[0] > 0.0)) return 0.0;
  double br[4];
  int nb = 0;
  br[nb++] = 0.0;
  // Critical points: 3 c3 s^2 + 2 c2 s + c1 = 0.
  const double A = 3.0 * c[3], B = 2.0 * c[2], C = c[1];
  double crit[2];
  int nc = 0;
  if (A != 0.0) {
    const double disc = B * B - 4.0 * A * C;
    if (disc >= 0.0) {
      const double sq = std::sqrt(disc);
      const double q = -0.5 * (B + (B >= 0 ? sq : -sq));  // stable quadratic roots
      if (q != 0.0) crit[nc++] = q / A;
      if (q != 0.0) crit[nc++] = C / q;
      else crit[nc++] = 0.0;
    }
  } else if (B != 0.0) {
    crit[nc++] = -C / B;
  }
  std::sort(crit, crit + nc);
  for (int i = 0; i < nc; ++i)
    if (crit[i] > 0.0 && crit[i] < hi) br[nb++] = crit[i];
  br[nb++] = hi;
  for (int i = 1; i < nb; ++i) {
    if (cubic(c, br[i]) > 0.0) continue;
    double a = br[i - 1], b = br[i];
    // Until a and b are neighbouring doubles (the midpoint then rounds to one of them: b - a, one
    // ulp, never falls below 1e-16 b, so that test alone ran all 200 halvings with nothing left
    // to halve after about 60).
    for (int it = 0; it < 200 && b - a > 1e-16 * b; ++it) {
      const double m = 0.5 * (a + b);
      if (!(m > a && m < b)) break;
      (cubic(c, m) > 0.0 ? a : b) = m;
    }
    return b;
  }
  return std::numeric_limits<double>::infinity();
}

double det3(const Vec3& a, const Vec3& b, const Vec3& c) { return a.dot(b.cross(c)); }

}  // namespace

CollapseStrategy::CollapseStrategy(TetWall& wall) : w_(wall) {
  pending_.assign(4 * static_cast<size_t>(wall.tet_count()), 0.0);
  pending_listed_.assign(4 * static_cast<size_t>(wall.tet_count()), 0);
  w_.record_added_triangles_ = true;
}

bool CollapseStrategy::movable_face(int slot) const {
  const Vec3i f = tet_face(w_.tets_[slot / 4], slot % 4);
  return !(w_.pinned_[f[0]] && w_.pinned_[f[1]] && w_.pinned_[f[2]]);
}

bool CollapseStrategy::idle() const { return !ripe_ && w_.overfull_.empty(); }

bool CollapseStrategy::resolvable(int slot) const {
  return pending_[slot] > 0.0 && pending_[slot] >= kResolvableFraction * w_.vol0_[slot / 4];
}

bool CollapseStrategy::ripe(int slot) const {
  return resolvable(slot) && pending_[slot] >= w_.params_.collapse_move_fraction * w_.vol0_[slot / 4];
}

void CollapseStrategy::add_pending(int slot, double q) {
  pending_[slot] += q;
  if (!pending_listed_[slot]) {
    pending_listed_[slot] = 1;
    pending_faces_.push_back(slot);
  }
  if (!ripe_ && ripe(slot)) ripe_ = true;
}

// A face none of whose nodes may move wears by whole-element removal instead.
bool CollapseStrategy::deposit(int slot, double q, const Vec3& wear_dir) {
  if (!movable_face(slot)) return false;
  add_pending(slot, q);
  w_.dir_[slot / 4] += wear_dir;
  return true;
}

// Carried debris moves the face it uncovers (exposed after this update).
bool CollapseStrategy::receive_carried(int nb, int from, double share, const Vec3& u) {
  const int slot = 4 * nb + w_.face_towards(nb, from);
  if (!movable_face(slot)) return false;
  add_pending(slot, share);
  w_.dir_[nb] += share * u;
  return true;
}

void CollapseStrategy::add_pending_of(int t, double& held) const {
  for (int k = 0; k < 4; ++k) held += pending_[4 * t + k];
}

void CollapseStrategy::take_pending_of(int t, double& held) {
  for (int k = 0; k < 4; ++k) {
    held += pending_[4 * t + k];
    pending_[4 * t + k] = 0.0;
  }
}

void CollapseStrategy::add_held(CompensatedSum& held) const {
  for (int slot : pending_faces_) held.add(pending_[slot]);
  held.add(-debt_);
}

void CollapseStrategy::add_stats(TetWallStats& s) const {
  s.collapse_moves = moves_;
  s.collapse_clamps = clamps_;
  s.collapse_rejected_moves = rejected_;
  s.degenerate_removed = degenerate_removed_;
  s.collapse_debt_m3 = debt_;
}

void CollapseStrategy::save_state(StateWriter& w) const { state_fields(*this, w); }
void CollapseStrategy::load_state(StateReader& r) {
  state_fields(*this, r);
  // The clearance cache describes the surface before the load: start it again.
  clearance_.clear();
  clearance_ref_.clear();
  no_measure_until_.clear();
  travel_ = clearance_reach_ = clearance_horizon_ = 0.0;
  w_.added_triangles_.clear();
  ripe_ = false;
  for (int slot : pending_faces_) ripe_ = ripe_ || ripe(slot);
}

void CollapseStrategy::pay_debt() {
  if (!(debt_ > 0.0)) return;
  double avail = 0.0;
  for (int slot : pending_faces_) avail += pending_[slot];
  if (!(avail > 0.0)) return;
  const double pay = std::min(debt_, avail);
  const double keep = (avail - pay) / avail;
  for (int slot : pending_faces_) pending_[slot] *= keep;
  debt_ -= pay;
  if (pay == avail) debt_ = std::max(debt_, 0.0);
}

// Keeps the pending list to live exposed faces with debris; debris on a face that is not exposed
// (cannot happen after finalize, kept as a guard) goes to the owning tet's accumulator.
void CollapseStrategy::tidy_pending() {
  size_t w = 0;
  for (size_t i = 0; i < pending_faces_.size(); ++i) {
    const int slot = pending_faces_[i];
    const int t = slot / 4;
    if (pending_[slot] > 0.0 && w_.alive_[t] && w_.face_tri_[slot] >= 0) {
      pending_faces_[w++] = slot;
      continue;
    }
    if (pending_[slot] != 0.0 && w_.alive_[t]) w_.add_debris(t, pending_[slot], Vec3::Zero());
    pending_[slot] = 0.0;
    pending_listed_[slot] = 0;
  }
  pending_faces_.resize(w);
}

void CollapseStrategy::pending_to_accumulators() {
  for (int slot : pending_faces_) {
    if (pending_[slot] > 0.0 && w_.alive_[slot / 4]) w_.add_debris(slot / 4, pending_[slot], Vec3::Zero());
    pending_[slot] = 0.0;
    pending_listed_[slot] = 0;
  }
  pending_faces_.clear();
}

// Run by check_move only, after its tets' orientations held and its filtered pass found a pair
// that intersects. Local and filtered: only the exposed triangles at the moved nodes are tested,
// each against the others and against the unmoved triangles the surface's grid finds within its
// bounding ball; boxes first, then triangles_intersect (plain-double filters, CGAL's exact
// predicates only where those cannot decide). Nothing scans the whole surface.
int CollapseStrategy::check_move_all_pairs(double s, double travel_after, std::vector<int>& involved) {
  // check_move's moved triangles (sorted) and which of them its clearances cover: pairs that cannot
  // meet are not looked at (the same pairs are found, in the same order).
  const std::vector<uint8_t>& safe = scratch_safe_;
  const std::vector<int>& tris = scratch_tris_;
  auto pos = [&](int v) { return moved_position(v, s); };
  const TriangleMesh& mesh = w_.mesh_;
  const int n_moved = static_cast<int>(tris.size());
  // Local corner list: each node once, moved nodes at their new position.
  if (local_of_.size() != w_.nodes_.size()) local_of_.assign(w_.nodes_.size(), -1);
  std::vector<Vec3>& pts = scratch_pts_;
  std::vector<int>& used = scratch_used_;
  pts.clear();
  used.clear();
  auto local = [&](int v) {
    if (local_of_[v] < 0) {
      local_of_[v] = static_cast<int>(pts.size());
      pts.push_back(pos(v));
      used.push_back(v);
    }
    return local_of_[v];
  };
  struct Box {
    Vec3 lo, hi;
  };
  auto box_of = [&](const Vec3i& f) {
    Box b{pts[f[0]], pts[f[0]]};
    for (int q = 1; q < 3; ++q) {
      b.lo = b.lo.cwiseMin(pts[f[q]]);
      b.hi = b.hi.cwiseMax(pts[f[q]]);
    }
    return b;
  };
  auto overlap = [](const Box& a, const Box& b) {
    return (a.lo.array() <= b.hi.array()).all() && (b.lo.array() <= a.hi.array()).all();
  };
  std::vector<Vec3i>& loc = scratch_loc_;
  std::vector<Box> boxes(n_moved);
  loc.resize(n_moved);
  for (int i = 0; i < n_moved; ++i) {
    const Vec3i& f = mesh.triangle(tris[i]);
    loc[i] = Vec3i(local(f[0]), local(f[1]), local(f[2]));
    boxes[i] = box_of(loc[i]);
  }
  std::vector<std::pair<int, int>> pairs;  // (global triangle ids)
  constexpr size_t kMaxPairs = 64;
  // Moved against moved: every pair of overlapping boxes once (sweep along x: O(n log n) plus the
  // overlaps, where all pairs would cost n^2 / 2 box tests for the thousands of triangles one
  // update can move under a loaded bed).
  std::vector<int>& order = scratch_order_;
  order.resize(n_moved);
  for (int i = 0; i < n_moved; ++i) order[i] = i;
  std::sort(order.begin(), order.end(), [&](int a, int b) { return boxes[a].lo.x() < boxes[b].lo.x(); });
  for (int oi = 0; oi < n_moved && pairs.size() < kMaxPairs; ++oi) {
    const int i = order[oi];
    for (int oj = oi + 1; oj < n_moved && pairs.size() < kMaxPairs; ++oj) {
      const int j = order[oj];
      if (boxes[j].lo.x() > boxes[i].hi.x()) break;
      if (safe[i] || safe[j]) continue;
      if (overlap(boxes[i], boxes[j]) && triangles_intersect(pts, loc[i], loc[j])) pairs.push_back({tris[i], tris[j]});
    }
  }
  // Moved against the unmoved triangles near each.
  std::vector<int>& around = scratch_around_;
  for (int i = 0; i < n_moved && pairs.size() < kMaxPairs; ++i) {
    if (safe[i]) continue;
    const Vec3 a = pts[loc[i][0]], b = pts[loc[i][1]], c = pts[loc[i][2]];
    const Vec3 m = (a + b + c) / 3.0;
    const double r = std::sqrt(std::max({(a - m).squaredNorm(), (b - m).squaredNorm(), (c - m).squaredNorm()}));
    around.clear();
    mesh.grid().query(m, r, [&](int id) {
      if (mesh.alive(id) && !std::binary_search(tris.begin(), tris.begin() + n_moved, id) && !clearance_holds(id, travel_after))
        around.push_back(id);
    });
    for (int id : around) {
      const Vec3i& f = mesh.triangle(id);
      const Vec3i g(local(f[0]), local(f[1]), local(f[2]));
      if (overlap(boxes[i], box_of(g)) && triangles_intersect(pts, loc[i], g)) {
        pairs.push_back({tris[i], id});
        if (pairs.size() >= kMaxPairs) break;
      }
    }
  }
  for (int v : used) local_of_[v] = -1;
  if (pairs.empty()) return 0;
  for (const auto& [x, y] : pairs)
    for (int id : {x, y})
      for (int q = 0; q < 3; ++q) {
        const int v = mesh.triangle(id)[q];
        if (node_mark_[v] >= 0) involved.push_back(v);
      }
  return 2;
}

IdMarks& CollapseStrategy::id_mark(int ids) {
  id_mark_.reserve_ids(static_cast<size_t>(ids));
  return id_mark_;
}

bool CollapseStrategy::clearance_holds(int id, double travel_after) const {
  if (!w_.params_.collapse_filtered_checks) return false;
  return static_cast<size_t>(id) < clearance_.size() && clearance_[id] >= 0.0 &&
         2.0 * (travel_after - clearance_ref_[id]) < clearance_[id];
}

void CollapseStrategy::forget_clearances_near_added() {
  const TriangleMesh& mesh = w_.mesh_;
  if (clearance_.size() < static_cast<size_t>(mesh.triangle_slots())) {
    clearance_.resize(mesh.triangle_slots(), -1.0);
    clearance_ref_.resize(mesh.triangle_slots(), 0.0);
    no_measure_until_.resize(mesh.triangle_slots(), 0.0);
  }
  // Past the horizon every clearance held has expired (travel only grows): nothing to forget.
  if (!(travel_ < clearance_horizon_)) {
    w_.added_triangles_.clear();
    return;
  }
  for (int id : w_.added_triangles_) {
    clearance_[id] = -1.0;
    if (!mesh.alive(id)) continue;
    // Every triangle within clearance_reach_ of the new one (the largest clearance held) may have
    // counted on it not being there.
    const Vec3i& f = mesh.triangle(id);
    const Vec3 a = w_.nodes_[f[0]], b = w_.nodes_[f[1]], c = w_.nodes_[f[2]];
    const Vec3 m = (a + b + c) / 3.0;
    const double r = std::sqrt(std::max({(a - m).squaredNorm(), (b - m).squaredNorm(), (c - m).squaredNorm()}));
    mesh.grid().query(m, r + clearance_reach_, [&](int t) { clearance_[t] = -1.0; });
  }
  w_.added_triangles_.clear();
}

template <class Pos>
bool CollapseStrategy::edge_wraps_in_move(int id, Pos pos) const {
  const TriangleMesh& mesh = w_.mesh_;
  auto turn_of_tets = [&](int p, int q) {
    double turn = 0.0;
    for (const int* it = w_.node_tets_.begin(p); it != w_.node_tets_.end(p); ++it) {
      if (!w_.alive_[*it]) continue;
      const Tet& x = w_.tets_[*it];
      int other[2], n = 0;
      bool has_q = false;
      for (int k = 0; k < 4; ++k) {
        if (x[k] == q) has_q = true;
        else if (x[k] != p && n < 2) other[n++] = x[k];
      }
      if (has_q) turn += dihedral_angle(pos(p), pos(q), pos(other[0]), pos(other[1]));
    }
    return turn;
  };
  const Vec3i& f = mesh.triangle(id);
  for (int k = 0; k < 3; ++k) {
    const int p = f[k], q = f[(k + 1) % 3], r = f[(k + 2) % 3];
    int across = -1, faces = 0;  // the exposed faces across edge pq, and the last one's third corner
    for (int g : mesh.triangles_at(p)) {
      const Vec3i& h = mesh.triangle(g);
      if (g == id || (h[0] != q && h[1] != q && h[2] != q)) continue;
      ++faces;
      across = h[0] != p && h[0] != q ? h[0] : (h[1] != p && h[1] != q ? h[1] : h[2]);
    }
    bool ambiguous = faces != 1;
    if (!ambiguous) {
      const std::vector<Vec3>& x = w_.nodes_;
      const double before = interior_angle(x[p], x[q], x[r], x[across]);
      const double after = interior_angle(pos(p), pos(q), pos(r), pos(across));
      if (interior_angle_wraps(before, after, ambiguous)) return true;
    }
    if (ambiguous && turns_full_circle(turn_of_tets(p, q))) return true;
  }
  return false;
}

Vec3 CollapseStrategy::moved_position(int v, double s) const {
  return node_mark_[v] >= 0 ? Vec3(w_.nodes_[v] + s * disp_[v]) : w_.nodes_[v];
}

// The exact predicate runs only on the tets the volume cubic (coef_, taken for this very field)
// leaves below kExactOrientationBelow of their original volume. Above that the cubic's sign is the
// orientation's: the cubic is exact in s, and what it cannot see (the moved positions rounded to
// their coordinates' ulps, its coefficients rounded) changes a volume by about 1e-16 of the
// coordinates times the element's face areas, orders of magnitude below 1e-3 of its volume unless
// the element is a sliver far from the origin. The clamp keeps every tet at or above
// collapse_min_volume_fraction of its volume; the exact test guards the rounding of the tets it
// takes there when that fraction is below kExactOrientationBelow. On the thin plate (2 mm, a = 1)
// none of 16 million tests was of a tet below it.
bool CollapseStrategy::orientations_hold(const std::vector<int>& affected, double s) const {
  for (size_t i = 0; i < affected.size(); ++i) {
    const int t = affected[i];
    if (cubic(coef_[i].data(), s) > kExactOrientationBelow * w_.vol0_[t]) continue;
    const Tet& e = w_.tets_[t];
    if (exact_tet_orientation(moved_position(e[0], s), moved_position(e[1], s), moved_position(e[2], s),
                              moved_position(e[3], s)) <= 0)
      return false;
  }
  return true;
}

std::vector<int>& CollapseStrategy::triangles_at_moved(const std::vector<int>& moved) {
  const TriangleMesh& mesh = w_.mesh_;
  std::vector<int>& tris = scratch_tris_;
  tris.clear();
  for (int v : moved)
    for (int id : mesh.triangles_at(v)) tris.push_back(id);
  sort_unique(tris, id_mark(mesh.triangle_slots()));
  return tris;
}

bool CollapseStrategy::any_edge_wraps(const std::vector<int>& moved, double s) {
  auto pos = [&](int v) { return moved_position(v, s); };
  for (int id : triangles_at_moved(moved))
    if (edge_wraps_in_move(id, pos)) return true;
  return false;
}

// The filtered pass: the same answer as testing every pair, with fewer pairs looked at. A triangle
// whose clearance (collapse_strategy.h) outlasts the surface's travel can meet no triangle; the
// others are tested against the moved triangles by a sweep and against the unmoved ones through
// the surface's grid, within a ball large enough to measure their clearance after the move when
// moves are small, which is kept when the move passes (every move check_move passes is made). When
// any pair intersects, check_move_all_pairs lists the pairs, so the nodes held still are the same
// as without the filter (TetWallParams::collapse_filtered_checks turns it off; test_clearance.cpp
// compares the two move by move). The clearance of a pair that already intersects is 0, so the
// filter stays exact where the surface already passes through itself.
int CollapseStrategy::check_move(const std::vector<int>& moved, const std::vector<int>& affected, double s,
                                 std::vector<int>& involved) {
  if (!orientations_hold(affected, s)) return 1;
  auto pos = [&](int v) { return moved_position(v, s); };
  forget_clearances_near_added();
  double step = 0.0;
  for (int v : moved) step = std::max(step, (s * disp_[v]).norm());
  const double travel_after = travel_ + step;
  const TriangleMesh& mesh = w_.mesh_;
  std::vector<int>& tris = triangles_at_moved(moved);
  const int n_moved = static_cast<int>(tris.size());
  if (local_of_.size() != w_.nodes_.size()) local_of_.assign(w_.nodes_.size(), -1);
  std::vector<Vec3>& pts = scratch_pts_;
  std::vector<int>& used = scratch_used_;
  pts.clear();
  used.clear();
  auto local = [&](int v) {
    if (local_of_[v] < 0) {
      local_of_[v] = static_cast<int>(pts.size());
      pts.push_back(pos(v));
      used.push_back(v);
    }
    return local_of_[v];
  };
  struct Box {
    Vec3 lo, hi;
  };
  auto box_of = [&](const Vec3i& f) {
    Box b{pts[f[0]], pts[f[0]]};
    for (int q = 1; q < 3; ++q) {
      b.lo = b.lo.cwiseMin(pts[f[q]]);
      b.hi = b.hi.cwiseMax(pts[f[q]]);
    }
    return b;
  };
  auto overlap = [](const Box& a, const Box& b) {
    return (a.lo.array() <= b.hi.array()).all() && (b.lo.array() <= a.hi.array()).all();
  };
  auto share_vertex = [](const Vec3i& x, const Vec3i& y) {
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j)
        if (x[i] == y[j]) return true;
    return false;
  };
  std::vector<Vec3i>& loc = scratch_loc_;
  std::vector<Box> boxes(n_moved);
  loc.resize(n_moved);
  std::vector<uint8_t>& safe = scratch_safe_;
  safe.assign(n_moved, 0);
  for (int i = 0; i < n_moved; ++i) {
    const int id = tris[i];
    safe[i] = clearance_holds(id, travel_after);  // it meets no triangle (collapse_strategy.h)
    if (safe[i]) continue;                         // nor is it tested: no corners, no box
    const Vec3i& f = mesh.triangle(id);
    loc[i] = Vec3i(local(f[0]), local(f[1]), local(f[2]));
    boxes[i] = box_of(loc[i]);
  }
  // The boundary edges must still turn through less than a full circle (edge_turns.h): positive
  // tets can wrap over their neighbours, which no surface test sees. The turn of an edge changes
  // continuously and, modulo 2 pi, it is the interior angle between the two exposed faces at the
  // edge, so an edge can wrap only where one of its faces moves, and only by passing through a
  // fold of the two (coplanar, third corners on one side), where their corner clearance is 0: a
  // covered triangle's edges cannot wrap. The others' edges are judged from the faces' angle
  // before and after the move; where that cannot tell (a change over pi / 2, or not two faces at
  // the edge) the live tets around the edge are summed.
  for (int i = 0; i < n_moved; ++i)
    if (!safe[i] && edge_wraps_in_move(tris[i], pos)) {
      for (int v : used) local_of_[v] = -1;
      return 4;
    }
  // Moved triangles by id (-1: not moved), for the pairs below.
  if (moved_index_.size() < static_cast<size_t>(mesh.triangle_slots())) moved_index_.resize(mesh.triangle_slots(), -1);
  for (int i = 0; i < n_moved; ++i) moved_index_[tris[i]] = i;
  bool hit = false;
  std::vector<double>& clear = scratch_clearance_;
  clear.assign(n_moved, -1.0);
  std::vector<int>& around = scratch_around_;
  // Only pairs of triangles neither of which is covered can meet. Moved against moved: a sweep
  // along x over the boxes of the moved triangles not covered. Moved against unmoved: the grid,
  // queried around each moved triangle not covered (the unmoved triangles are where the grid has
  // them, so a ball holding the moved triangle finds all that can meet it).
  std::vector<int>& order = scratch_order_;
  order.clear();
  for (int i = 0; i < n_moved; ++i)
    if (!safe[i]) order.push_back(i);
  std::sort(order.begin(), order.end(), [&](int x, int y) { return boxes[x].lo.x() < boxes[y].lo.x(); });
  for (size_t oi = 0; oi < order.size() && !hit; ++oi) {
    const int i = order[oi];
    for (size_t oj = oi + 1; oj < order.size(); ++oj) {
      const int j = order[oj];
      if (boxes[j].lo.x() > boxes[i].hi.x()) break;
      if (overlap(boxes[i], boxes[j]) && triangles_intersect(pts, loc[i], loc[j])) {
        hit = true;
        break;
      }
    }
  }
  for (int i = 0; i < n_moved && !hit; ++i) {
    if (safe[i]) continue;
    const Vec3i& fi = mesh.triangle(tris[i]);
    const Vec3 T[3] = {pts[loc[i][0]], pts[loc[i][1]], pts[loc[i][2]]};
    const Vec3 m = (T[0] + T[1] + T[2]) / 3.0;
    const double r = std::sqrt(std::max({(T[0] - m).squaredNorm(), (T[1] - m).squaredNorm(), (T[2] - m).squaredNorm()}));
    // Clearance sought up to r beyond the triangle; moved triangles sit up to `step` from where the
    // grid has them (so every one within r is found too). Only worth measuring when moves are small
    // against the triangle (else it is used up by the next few moves).
    const bool measure = step < 0.05 * r && !(travel_after < no_measure_until_[tris[i]]);
    around.clear();
    mesh.grid().query(m, measure ? 2.0 * r + step : r, [&](int id) {
      if (mesh.alive(id) && id != tris[i]) around.push_back(id);
    });
    double c = measure ? r : -1.0;
    for (int id : around) {
      const Vec3i& f = mesh.triangle(id);
      if (measure && !share_vertex(fi, f)) {
        const Vec3 G[3] = {pos(f[0]), pos(f[1]), pos(f[2])};
        c = std::min(c, separation_lower_bound(T, G));
      }
      if (moved_index_[id] >= 0 || clearance_holds(id, travel_after)) continue;
      const Vec3i g(local(f[0]), local(f[1]), local(f[2]));
      if (overlap(boxes[i], box_of(g)) && triangles_intersect(pts, loc[i], g)) {
        hit = true;
        break;
      }
    }
    // The triangles around its corners: how far each is from folding onto it or meeting it.
    if (measure && !hit)
      for (int q = 0; q < 3; ++q)
        for (int id : mesh.triangles_at(fi[q]))
          if (id != tris[i]) {
            const Vec3i& f = mesh.triangle(id);
            c = std::min(c, corner_clearance(pts, loc[i], Vec3i(local(f[0]), local(f[1]), local(f[2]))));
          }
    clear[i] = c;
  }
  for (int i = 0; i < n_moved; ++i) moved_index_[tris[i]] = -1;
  for (int v : used) local_of_[v] = -1;
  if (hit) return check_move_all_pairs(s, travel_after, involved);
  for (int i = 0; i < n_moved; ++i) {
    if (safe[i]) continue;
    clearance_[tris[i]] = clear[i];  // -1 where not measured
    clearance_ref_[tris[i]] = travel_after;
    // A clearance that moves like this one use up within a few moves (a pit, a rough patch) does
    // not pay for its measurement: none again until the surface has travelled 8 such clearances and
    // half the largest one held.
    if (clear[i] >= 0.0 && clear[i] < 8.0 * step) no_measure_until_[tris[i]] = travel_after + 8.0 * clear[i] + 0.5 * clearance_reach_;
    clearance_reach_ = std::max(clearance_reach_, clear[i]);
    if (clear[i] >= 0.0) clearance_horizon_ = std::max(clearance_horizon_, travel_after + 0.5 * clear[i]);
  }
  move_travel_ = step;
  return 0;
}

void CollapseStrategy::update(double time) {
  const double eps = w_.params_.collapse_min_volume_fraction;
  if (disp_.size() != w_.nodes_.size()) {
    disp_.assign(w_.nodes_.size(), Vec3::Zero());
    node_mark_.assign(w_.nodes_.size(), -1);
    blocked_.assign(w_.nodes_.size(), 0);
    travelled_.assign(w_.nodes_.size(), 0.0);
    travel_limit_.assign(w_.nodes_.size(), std::numeric_limits<double>::infinity());
    for (int v = 0; v < static_cast<int>(w_.nodes_.size()); ++v)
      for (const int* p = w_.node_tets_.begin(v); p != w_.node_tets_.end(v); ++p)
        travel_limit_[v] = std::min(travel_limit_[v], kMaxTravelPerUpdate * std::cbrt(6.0 * w_.vol0_[*p]));
  }
  std::vector<int> blocked_list, travelled_list;
  auto removals = [&](std::vector<int>& doomed) {
    if (!w_.overfull_.empty()) w_.cascade(doomed);
    if (!doomed.empty()) w_.finalize(time, doomed);
  };
  // Whole-element removals first (faces that cannot move, debris carried onto dead faces).
  {
    std::vector<int> doomed;
    removals(doomed);
  }
  int retries = 0;
  for (int iter = 0; iter < kMaxSubIterations; ++iter) {
    pay_debt();
    tidy_pending();
    // Sub-iterations go on while some face is ripe; what is left below that everywhere (a matched
    // move's rounding residue, the tail of a move that could not match its debris) waits, held,
    // for more. Why: where the faces' asks cancel at shared nodes (the flanks of a pit) a move
    // realises a small part of its debris even at the scale cap, and under fast wear the updates
    // went on for up to 64 sub-iterations of ever smaller remainders, each checking every moved
    // triangle (`bench wear`, 5 mm floor at a = 1e6: 7.4 moves per update).
    if (std::none_of(pending_faces_.begin(), pending_faces_.end(), [&](int slot) { return ripe(slot); })) break;

    // 1. Displacement field. Faces none of whose nodes may move wear by removal instead.
    std::vector<int> moved;
    bool diverted = false;
    for (int slot : pending_faces_) {
      const int t = slot / 4;
      const Vec3i f = tet_face(w_.tets_[t], slot % 4);
      bool movable = false;
      for (int i = 0; i < 3; ++i) movable = movable || !(w_.pinned_[f[i]] || blocked_[f[i]]);
      const Vec3 a = triangle_area_vector(w_.nodes_[f[0]], w_.nodes_[f[1]], w_.nodes_[f[2]]);
      const double area = a.norm();
      if (!movable || !(area > 0.0)) {
        w_.add_debris(t, pending_[slot], Vec3::Zero());
        pending_[slot] = 0.0;
        diverted = true;
        continue;
      }
      const Vec3 ask = -(pending_[slot] / 3.0) * (a / area);
      for (int i = 0; i < 3; ++i) {
        const int v = f[i];
        if (w_.pinned_[v] || blocked_[v]) continue;
        if (node_mark_[v] < 0) {
          node_mark_[v] = static_cast<int>(moved.size());
          moved.push_back(v);
          disp_[v] = Vec3::Zero();
        }
        disp_[v] += ask;
      }
    }
    auto clear_marks = [&]() {
      for (int v : moved) {
        node_mark_[v] = -1;
        disp_[v] = Vec3::Zero();
      }
    };
    if (diverted) {
      clear_marks();
      tidy_pending();
      std::vector<int> doomed;
      removals(doomed);
      continue;
    }
    double Q = 0.0;
    for (int slot : pending_faces_) Q += pending_[slot];
    if (moved.empty() || !(Q > 0.0)) break;
    for (int v : moved) {
      double share = 0.0;
      for (int id : w_.mesh_.triangles_at(v)) share += w_.mesh_.area(id) / 3.0;
      disp_[v] = share > 0.0 ? Vec3(disp_[v] / share) : Vec3::Zero();
    }

    // 2. Cubic volume change of every live tet around a moved node.
    const uint32_t ep = w_.next_epoch();
    std::vector<int> affected;
    for (int v : moved)
      for (const int* p = w_.node_tets_.begin(v); p != w_.node_tets_.end(v); ++p)
        if (w_.alive_[*p] && w_.visit_epoch_[*p] != ep) {
          w_.visit_epoch_[*p] = ep;
          affected.push_back(*p);
        }
    sort_unique(affected, id_mark(w_.tet_count()));
    std::vector<std::array<double, 4>>& coef = coef_;
    coef.resize(affected.size());
    double total[4];  // Q + dL(s)
    auto d = [&](int v) -> Vec3 { return node_mark_[v] >= 0 ? disp_[v] : Vec3::Zero(); };
    auto cubics = [&]() {
      total[0] = Q;
      total[1] = total[2] = total[3] = 0.0;
      for (size_t i = 0; i < affected.size(); ++i) {
        const Tet& e = w_.tets_[affected[i]];
        const Vec3 e1 = w_.nodes_[e[1]] - w_.nodes_[e[0]], e2 = w_.nodes_[e[2]] - w_.nodes_[e[0]], e3 = w_.nodes_[e[3]] - w_.nodes_[e[0]];
        const Vec3 d1 = d(e[1]) - d(e[0]), d2 = d(e[2]) - d(e[0]), d3 = d(e[3]) - d(e[0]);
        auto& c = coef[i];
        c[0] = w_.vol_[affected[i]];
        c[1] = (det3(d1, e2, e3) + det3(e1, d2, e3) + det3(e1, e2, d3)) / 6.0;
        c[2] = (det3(d1, d2, e3) + det3(d1, e2, d3) + det3(e1, d2, d3)) / 6.0;
        c[3] = det3(d1, d2, d3) / 6.0;
        for (int q = 1; q < 4; ++q) total[q] += c[q];
      }
    };
    cubics();
    const double s_star = first_root(total, kScaleCap);
    double s = std::min(s_star, kScaleCap);
    // 3. Clamp at the first tet reaching the degeneracy limit.
    bool clamped = false;
    // The first scale in (0, s] at which affected tet i reaches its degeneracy limit, or s when it
    // does not before s.
    auto limit_root = [&](size_t i) {
      double c[4] = {coef[i][0] - eps * w_.vol0_[affected[i]], coef[i][1], coef[i][2], coef[i][3]};
      // No root in (0, s] when the terms in s cannot outweigh c0 there (a margin far above the
      // rounding of first_root's evaluations): most tets are far from their limit.
      const double reach = s * (std::abs(c[1]) + s * (std::abs(c[2]) + s * std::abs(c[3])));
      if (c[0] > 0.0 && reach * (1.0 + 1e-12) < c[0]) return s;
      return std::min(s, first_root(c, s));
    };
    auto clamp = [&]() {
      for (size_t i = 0; i < affected.size(); ++i) {
        const double r = limit_root(i);
        if (r < s) {
          s = r;
          clamped = true;
        }
      }
    };
    // 3a. The degeneracy cut, node by node: the moved nodes of a tet that the move would take to its
    // limit before s move only as far as that tet allows (the least such fraction of their move
    // over their tets) and are held still after the move, all in the same pass, as the travel
    // budget does; the clamp then cuts the whole move only where the cut field still reaches a
    // limit. Why: cutting the whole move at the first tet to degenerate took one sub-iteration per
    // degenerating tet under fast wear, each checking every moved triangle again (`bench wear`'s
    // 5 mm floor at a = 1e6: 5.8 moves per update, nearly all clamped).
    std::vector<int> spent;
    {
      std::vector<double> part(moved.size(), 1.0);
      for (size_t i = 0; i < affected.size(); ++i) {
        const double r = limit_root(i);
        if (!(r < s)) continue;
        for (int v : w_.tets_[affected[i]])
          if (node_mark_[v] >= 0) part[node_mark_[v]] = std::min(part[node_mark_[v]], r / s);
        clamped = true;
      }
      if (clamped) {
        for (size_t k = 0; k < moved.size(); ++k)
          if (part[k] < 1.0) {
            disp_[moved[k]] *= part[k];
            spent.push_back(moved[k]);
          }
        cubics();
        clamp();  // without a cut, no tet reaches its limit before s: the clamp would find none
      }
    }
    // 3b. The travel budget: nodes this move would take past theirs move only to it (and are held
    // still after the move); the cubics and the clamp are taken again for the field so cut.
    const size_t cut_at_limits = spent.size();
    for (int v : moved) {
      const double len = disp_[v].norm();
      const double left = std::max(0.0, travel_limit_[v] - travelled_[v]);
      if (!(s * len > left)) continue;
      disp_[v] *= left / (s * len);
      spent.push_back(v);
    }
    if (spent.size() > cut_at_limits) {
      cubics();
      clamp();
    }
    if (clamped) ++clamps_;  // moves cut or clamped at a degeneracy limit (a budget cut is not one)
    // 4. Validity. The move must take volume away: where the faces' normals disagree (a rough
    // patch, the rim of a hole) the field can leave the live volume as it is or grow it, and the
    // scale cap would then book a negative removed volume; such faces wear by removal this time.
    std::vector<int> involved;
    int bad = 0;
    if (s > 0.0) bad = cubic(total, s) < Q ? check_move(moved, affected, s, involved) : 3;
    // A wrap that the smallest halving would still make is a fold already closed to rounding (a
    // sliver ridge): halving cannot help, and on the a = 200 thin plate 80% of the halvings ran all
    // kMaxHalvings checks in vain. One wrap test of that smallest move decides (it costs no grid
    // query); such faces wear by removal this update.
    if (bad == 4) bad = any_edge_wraps(moved, std::ldexp(s, -kMaxHalvings)) ? 5 : 1;  // a probe, not a check
    for (int h = 0; (bad == 1 || bad == 4) && h < kMaxHalvings; ++h) {
      ++rejected_;
      s *= 0.5;
      clamped = false;
      bad = check_move(moved, affected, s, involved);
    }
    if (bad != 0) {
      ++rejected_;
      clear_marks();
      // No positive move, none that loses volume, or a surface still passing through itself after
      // kMaxIntersectionRetries recomputations: the faces wear by removal this time (each retry
      // costs a whole pass, and a rough surface would otherwise retry up to kMaxSubIterations
      // times per update).
      if (bad != 2 || ++retries > kMaxIntersectionRetries) {
        pending_to_accumulators();
        std::vector<int> doomed;
        removals(doomed);
        break;
      }
      for (int v : involved)
        if (!blocked_[v]) {
          blocked_[v] = 1;
          blocked_list.push_back(v);
        }
      continue;
    }
    // Commit the move: the volume lost is measured from the moved nodes directly.
    std::vector<Vec3> positions(moved.size());
    for (size_t i = 0; i < moved.size(); ++i) {
      const int v = moved[i];
      w_.nodes_[v] += s * disp_[v];
      positions[i] = w_.nodes_[v];
    }
    w_.mesh_.move_vertices(moved, positions);
    travel_ += move_travel_;  // the step check_move measured for this very move
    for (int v : moved) {
      if (travelled_[v] == 0.0) travelled_list.push_back(v);
      travelled_[v] += s * disp_[v].norm();
    }
    for (int v : spent)
      if (!blocked_[v]) {
        blocked_[v] = 1;
        blocked_list.push_back(v);
      }
    clear_marks();
    CompensatedSum realized;
    for (int t : affected) {
      const Tet& e = w_.tets_[t];
      const double v = tet_signed_volume(w_.nodes_[e[0]], w_.nodes_[e[1]], w_.nodes_[e[2]], w_.nodes_[e[3]]);
      realized.add(w_.vol_[t]);
      realized.add(-v);
      w_.vol_[t] = v;
    }
    const double got = realized.value();
    w_.removed_.add(got);
    ++moves_;
    const double keep = got >= Q ? 0.0 : (Q - got) / Q;
    for (int slot : pending_faces_) pending_[slot] *= keep;
    if (got > Q) debt_ += got - Q;  // rounding (or the scale cap) overshoot: repaid like a debt

    // Degenerate tets leave, paying their remaining volume from the debris they carry.
    std::vector<int> doomed;
    for (int t : affected) {
      if (!(w_.vol_[t] <= eps * w_.vol0_[t] * (1.0 + 1e-9))) continue;
      w_.doomed_[t] = 1;
      doomed.push_back(t);
      ++degenerate_removed_;
      ++w_.removed_elements_;
      const double remaining = w_.vol_[t];
      w_.removed_.add(remaining);
      double own = w_.debris_[t];
      w_.debris_[t] = 0.0;
      take_pending_of(t, own);
      const double pay = std::min(remaining, own);
      debt_ += remaining - pay;
      w_.carry(t, own - pay, w_.overfull_);
      w_.dir_[t] = Vec3::Zero();
    }
    removals(doomed);
    if (!clamped && spent.empty() && doomed.empty() && s >= s_star) break;  // the debris is matched
  }
  for (int v : blocked_list) blocked_[v] = 0;
  for (int v : travelled_list) travelled_[v] = 0.0;
  // What a capped or clamped update left (or debris carried onto faces late in it) waits for more
  // debris unless it is still ripe.
  ripe_ = false;
  for (int slot : pending_faces_) ripe_ = ripe_ || ripe(slot);
}

}  // namespace tw
