// The tetrahedral wall: construction, contacts, debris booking, the removal cascade and carry rule
// (shared by both modes), output and checkpoints. Topology (fragments, holes, surface updates) is
// in tet_wall_topology.cpp; what each mode does with the debris in removal_strategy.cpp and
// collapse_strategy.cpp.
#include "tet_wall.h"

#include <algorithm>
#include <chrono>
#include <stdexcept>
#include <string>

#include "validity_checks.h"

namespace tw {

namespace {

std::string face_str(const Vec3i& f) {
  return "(" + std::to_string(f[0]) + ", " + std::to_string(f[1]) + ", " + std::to_string(f[2]) + ")";
}

std::array<int, 3> sorted3(int a, int b, int c) {
  std::array<int, 3> s{a, b, c};
  std::sort(s.begin(), s.end());
  return s;
}

}  // namespace

TetWall::BoundaryIndex TetWall::boundary_index() const {
  BoundaryIndex index;
  for (int t = 0; t < static_cast<int>(tets_.size()); ++t)
    for (int k = 0; k < 4; ++k)
      if (adj_[t][k] < 0) {
        const Vec3i f = tet_face(tets_[t], k);
        index.push_back({sorted3(f[0], f[1], f[2]), 4 * t + k});
      }
  std::sort(index.begin(), index.end());
  return index;
}

int TetWall::boundary_slot(const BoundaryIndex& index, int a, int b, int c) {
  const auto key = sorted3(a, b, c);
  auto it = std::lower_bound(index.begin(), index.end(), std::make_pair(key, -1));
  return (it == index.end() || it->first != key) ? -1 : it->second;
}

TetWall::TetWall(std::vector<Vec3> nodes, std::vector<Tet> tets, const std::vector<Vec3i>& anchor_faces,
                 const std::vector<Vec3i>& nowear_faces, TetWallParams params)
    : params_(params), nodes_(std::move(nodes)), tets_(std::move(tets)) {
  if (params_.update_interval_steps < 1)
    throw std::invalid_argument("tet wall: update_interval_steps must be >= 1, got " +
                                std::to_string(params_.update_interval_steps));
  if (!(params_.collapse_min_volume_fraction > 0.0 && params_.collapse_min_volume_fraction < 1.0))
    throw std::invalid_argument("tet wall: collapse_min_volume_fraction must lie in (0, 1), got " +
                                std::to_string(params_.collapse_min_volume_fraction));
  if (!(params_.collapse_move_fraction >= 0.0 && params_.collapse_move_fraction <= 1.0))
    throw std::invalid_argument("tet wall: collapse_move_fraction must lie in [0, 1], got " +
                                std::to_string(params_.collapse_move_fraction));
  if (tets_.empty()) throw std::invalid_argument("tet wall: the mesh has no tetrahedra");
  for (size_t i = 0; i < nodes_.size(); ++i)
    if (!nodes_[i].allFinite())
      throw std::invalid_argument("tet wall: node " + std::to_string(i) + " has a non-finite coordinate");
  const int n_nodes = static_cast<int>(nodes_.size());
  const int m = static_cast<int>(tets_.size());
  check_tet_indices(tets_, n_nodes);

  // Orientation by exact predicate: degenerate tets are rejected, negative ones renumbered.
  for (int t = 0; t < m; ++t) {
    Tet& e = tets_[t];
    const int o = exact_tet_orientation(nodes_[e[0]], nodes_[e[1]], nodes_[e[2]], nodes_[e[3]]);
    if (o == 0)
      throw std::invalid_argument("tet wall: tet " + std::to_string(t) +
                                  " is degenerate (its four nodes are coplanar); remesh the geometry");
    if (o < 0) std::swap(e[2], e[3]);
  }
  vol0_ = tet_volumes(nodes_, tets_);
  vol_ = vol0_;
  nodes0_ = nodes_;
  CompensatedSum v0;
  for (double v : vol0_) v0.add(v);
  initial_volume_ = v0.value();
  adj_ = tet_face_adjacency(tets_, n_nodes);

  // Face flags from the physical groups: each group face must be a boundary face.
  face_flags_.assign(4 * static_cast<size_t>(m), 0);
  const BoundaryIndex boundary = boundary_index();
  auto flag = [&](const std::vector<Vec3i>& faces, uint8_t bit, const char* group) {
    for (size_t i = 0; i < faces.size(); ++i) {
      const Vec3i& f = faces[i];
      const int slot = boundary_slot(boundary, f[0], f[1], f[2]);
      if (slot < 0)
        throw std::invalid_argument(std::string("tet wall: ") + group + " face " + std::to_string(i) + " " +
                                    face_str(f) + " is not a boundary face of the mesh; physical "
                                    "surface groups must lie on the meshed volume's surface");
      face_flags_[slot] |= bit;
    }
  };
  flag(anchor_faces, kAnchor, "anchor");
  flag(nowear_faces, kNowear, "nowear");
  has_anchor_ = !anchor_faces.empty();
  anchored_.assign(m, 0);
  pinned_.assign(n_nodes, 0);
  for (int t = 0; t < m; ++t)
    for (int k = 0; k < 4; ++k)
      if (face_flags_[4 * t + k]) {
        if (face_flags_[4 * t + k] & kAnchor) anchored_[t] = 1;
        const Vec3i f = tet_face(tets_[t], k);
        for (int i = 0; i < 3; ++i) pinned_[f[i]] = 1;  // collapse mode never moves these nodes
      }

  // The exposed surface: triangle i of the initial mesh is boundary face i in slot order.
  std::vector<Vec3i> tris;
  face_tri_.assign(4 * static_cast<size_t>(m), -1);
  for (int t = 0; t < m; ++t)
    for (int k = 0; k < 4; ++k)
      if (adj_[t][k] < 0) {
        face_tri_[4 * t + k] = static_cast<int>(tris.size());
        tri_face_.push_back(4 * t + k);
        tris.push_back(tet_face(tets_[t], k));
      }
  mesh_ = TriangleMesh(nodes_, tris, params_.surface);

  alive_.assign(m, 1);
  debris_.assign(m, 0.0);
  dir_.assign(m, Vec3::Zero());
  queued_.assign(m, 0);
  doomed_.assign(m, 0);
  visit_epoch_.assign(m, 0);
  visit_group_.assign(m, -1);
  init_topology();
  strategy_ = make_wear_strategy(params_.mode, *this);
}

TetWall::~TetWall() = default;

uint32_t TetWall::next_epoch() {
  if (++epoch_ == 0) {
    std::fill(visit_epoch_.begin(), visit_epoch_.end(), 0);
    std::fill(node_epoch_.begin(), node_epoch_.end(), 0);
    epoch_ = 1;
  }
  return epoch_;
}

int TetWall::face_of_triangle(int tri) const {
  if (tri < 0 || tri >= static_cast<int>(tri_face_.size())) return -1;
  return tri_face_[tri];
}

int TetWall::face_towards(int t, int nb) const {
  for (int k = 0; k < 4; ++k)
    if (adj_[t][k] == nb) return k;
  throw std::logic_error("tet wall: tets " + std::to_string(t) + " and " + std::to_string(nb) +
                         " are not neighbours");
}

Vec3 TetWall::centroid(int t) const {
  const Tet& e = tets_[t];
  return 0.25 * (nodes_[e[0]] + nodes_[e[1]] + nodes_[e[2]] + nodes_[e[3]]);
}

// --- contacts ------------------------------------------------------------------------------------

void TetWall::touches_after(const Vec3& x, double r, int64_t previous, std::vector<WallTouch>& out) const {
  const size_t first = out.size();
  const Vec3 xb = pose_.to_body(x);
  mesh_.touches(xb, r, previous, out);
  if (joined_) add_image_touches(xb, r, first, out);
  for (size_t i = first; i < out.size(); ++i) {
    out[i].point = pose_.to_world(out[i].point);
    out[i].normal = pose_.dir_to_world(out[i].normal);
  }
}

// --- debris --------------------------------------------------------------------------------------

void TetWall::deposit(const WallContactRecord& c, double q) {
  if (!(q >= 0.0) || !std::isfinite(q))
    throw std::invalid_argument("tet wall: debris volume must be finite and >= 0, got " + std::to_string(q));
  if (q == 0.0) return;
  total_.add(q);
  const int slot = (c.feature >= 0 && c.feature < static_cast<int64_t>(tri_face_.size()))
                       ? tri_face_[static_cast<size_t>(c.feature)] : -1;
  if (slot < 0) {  // a triangle that no longer exists: no material to book it on
    ++stale_;
    lost_.add(q);
    return;
  }
  const Vec3 wear_dir = -q * c.normal_body;  // into the wall: the contact normal points out of it
  if (recording_) {
    field_.volume_m3[slot] += q;
    // A contact with the mesh's image across joined ends lies one period off the mesh.
    field_.weighted_point[slot] += q * (joined_ ? into_period(c.point_body) : c.point_body);
    field_.weighted_inward[slot] += wear_dir;
  }
  book_on_face(slot, q, wear_dir);
}

void TetWall::book_on_face(int slot, double q, const Vec3& wear_dir) {
  if (face_flags_[slot] & kNowear) {
    unwearable_.add(q);
    return;
  }
  if (!strategy_->deposit(slot, q, wear_dir)) add_debris(slot / 4, q, wear_dir);
}

void TetWall::add_debris(int t, double q, const Vec3& dir_weighted) {
  debris_[t] += q;
  dir_[t] += dir_weighted;
  if (!queued_[t] && (doomed_[t] || debris_[t] >= vol_[t])) {
    queued_[t] = 1;
    overfull_.push_back(t);
  }
}

void TetWall::end_step(double t, int64_t step) {
  if (++steps_since_update_ >= params_.update_interval_steps) {
    steps_since_update_ = 0;
    update(t);
  }
}

void TetWall::update(double t) {
  ++updates_;
  if (strategy_->idle()) return;  // nothing to do: O(1)
  const auto start = std::chrono::steady_clock::now();
  strategy_->update(t);
  update_time_s_ += std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

// Removal cascade. A FIFO of tets whose debris reached their volume: each is removed once (its
// volume booked as removed) and its excess carried behind it. A tet removed earlier in the same
// update that receives carried debris forwards it on (removals within one update are
// simultaneous, so debris passes through them to the material behind); the number of forwards is
// bounded, so the cascade always finishes (what a hit bound leaves is booked as lost and counted).
void TetWall::cascade(std::vector<int>& doomed) {
  std::vector<int> queue;
  queue.swap(overfull_);
  const int64_t max_forwards = 64 + 16 * static_cast<int64_t>(queue.size());
  int64_t forwards = 0;
  for (size_t head = 0; head < queue.size(); ++head) {
    const int t = queue[head];
    queued_[t] = 0;
    if (!alive_[t]) continue;
    if (doomed_[t]) {
      const double pool = debris_[t];
      debris_[t] = 0.0;
      if (++forwards > max_forwards + 16 * static_cast<int64_t>(doomed.size())) {
        ++carry_hits_;
        lost_.add(pool);
        continue;
      }
      carry(t, pool, queue);
      dir_[t] = Vec3::Zero();  // a forwarded packet leaves with its direction
      continue;
    }
    if (debris_[t] < vol_[t]) continue;
    doomed_[t] = 1;
    doomed.push_back(t);
    ++removed_elements_;
    removed_.add(vol_[t]);
    double held = debris_[t];
    debris_[t] = 0.0;
    strategy_->take_pending_of(t, held);  // debris still waiting on its faces goes with it
    carry(t, held - vol_[t], queue);
    // From now on dir_ of this tet sums only the packets it forwards, so debris that passed
    // through it keeps its own direction (and a packet cannot bounce straight back).
    dir_[t] = Vec3::Zero();
  }
}

// Carry rule. The excess of a removed tet goes to the live tets BEHIND it along its wear
// direction u (the debris-weighted mean inward contact normal): across each face whose outward
// area vector a_k has a_k . u > 0, to a neighbour whose centroid lies further along u, in shares
// a_k . u -- the face's projected area, i.e. the share of a wear front advancing along u that
// passes through that face. Why: Archard debris is material worn off where the particles press,
// and the front moves into the wall along the contact normal; splitting among all neighbours by
// area instead would push wear sideways, widening pits and delaying breakthrough. With nothing
// live behind (the front has broken through) the excess found no material: it is booked as lost.
// The centroid condition makes every forward step advance along u, so forwarding terminates; a
// skewed tet whose back neighbours all fail it gives to those that are live and not removed in
// this update (no forwarding, so no cycle). When the contact normals cancel (u undefined), the
// excess goes to the live, not yet removed neighbours by face area.
void TetWall::carry(int from, double pool, std::vector<int>& queue) {
  if (!(pool > 0.0)) return;
  const Vec3 d = dir_[from];
  const double dn = d.norm();
  const bool directed = dn > 0.0 && std::isfinite(dn);
  const Vec3 u = directed ? Vec3(d / dn) : Vec3::Zero();
  const Tet& e = tets_[from];
  const Vec3 c_from = centroid(from);
  int nbs[4];
  double w[4];
  int n = 0;
  double sum = 0.0;
  // pass 0: behind along u with the centroid advancing; pass 1 (only if pass 0 found nothing):
  // behind along u, live and not removed in this update, centroid test dropped (skewed tets).
  for (int pass = 0; pass < 2 && n == 0; ++pass)
    for (int k = 0; k < 4; ++k) {
      const Across to = across(from, k);   // with joined ends, also across the seam
      const int nb = to.tet;
      if (nb < 0 || !alive_[nb]) continue;
      const Vec3 a = triangle_area_vector(nodes_[e[kTetFace[k][0]]], nodes_[e[kTetFace[k][1]]],
                                          nodes_[e[kTetFace[k][2]]]);
      double wk;
      if (directed) {
        wk = a.dot(u);
        if (!(wk > 0.0)) continue;
        if (pass == 0 && !((centroid(nb) + to.offset - c_from).dot(u) > 0.0)) continue;
        if (pass == 1 && doomed_[nb]) continue;
      } else {
        if (pass == 1 || doomed_[nb]) continue;
        wk = a.norm();
      }
      nbs[n] = nb;
      w[n] = wk;
      sum += wk;
      ++n;
    }
  if (n == 0 || !(sum > 0.0)) {
    lost_.add(pool);
    return;
  }
  double given = 0.0;
  for (int i = 0; i < n; ++i) {
    const double share = (i + 1 == n) ? pool - given : pool * (w[i] / sum);
    given += share;
    const int nb = nbs[i];
    if (!doomed_[nb] && strategy_->receive_carried(nb, from, share, u)) continue;
    debris_[nb] += share;
    dir_[nb] += share * u;
    if (!queued_[nb] && (doomed_[nb] || debris_[nb] >= vol_[nb])) {
      queued_[nb] = 1;
      queue.push_back(nb);
    }
  }
}

// --- output --------------------------------------------------------------------------------------

void TetWall::surface(std::vector<Vec3>& vertices, std::vector<Eigen::Vector3i>& triangles) const {
  std::vector<Vec3i> tris;
  std::vector<int> ids;
  mesh_.live_triangles(tris, ids);
  std::vector<int> map(nodes_.size(), -1);
  vertices.clear();
  triangles.clear();
  triangles.reserve(tris.size());
  for (const Vec3i& f : tris) {
    Vec3i g;
    for (int i = 0; i < 3; ++i) {
      if (map[f[i]] < 0) {
        map[f[i]] = static_cast<int>(vertices.size());
        vertices.push_back(pose_.to_world(mesh_.vertex(f[i])));
      }
      g[i] = map[f[i]];
    }
    triangles.push_back(g);
  }
}

std::vector<WallField> TetWall::surface_fields() const {
  std::vector<Vec3i> tris;
  std::vector<int> ids;
  mesh_.live_triangles(tris, ids);
  WallField frac{"debris_fraction", {}}, owner{"tet", {}}, nowear{"nowear", {}};
  for (int id : ids) {
    const int slot = tri_face_[id];
    const int t = slot / 4;
    double held = debris_[t];
    strategy_->add_pending_of(t, held);
    frac.values.push_back((vol0_[t] - vol_[t] + held) / vol0_[t]);
    owner.values.push_back(t);
    nowear.values.push_back((face_flags_[slot] & kNowear) ? 1.0 : 0.0);
  }
  return {frac, owner, nowear};
}

void TetWall::live_tets(std::vector<Vec3>& nodes_world, std::vector<Tet>& tets,
                        std::vector<double>& debris_fraction, std::vector<int>& ids) const {
  nodes_world.resize(nodes_.size());
  for (size_t i = 0; i < nodes_.size(); ++i) nodes_world[i] = pose_.to_world(nodes_[i]);
  tets.clear();
  debris_fraction.clear();
  ids.clear();
  for (int t = 0; t < tet_count(); ++t) {
    if (!alive_[t]) continue;
    double held = debris_[t];
    strategy_->add_pending_of(t, held);
    tets.push_back(tets_[t]);
    debris_fraction.push_back((vol0_[t] - vol_[t] + held) / vol0_[t]);
    ids.push_back(t);
  }
}

TetWallStats TetWall::stats() const {
  TetWallStats s;
  CompensatedSum held, live;
  for (int t = 0; t < tet_count(); ++t)
    if (alive_[t]) {
      held.add(debris_[t]);
      live.add(vol_[t]);
      ++s.live_elements;
    }
  strategy_->add_held(held);
  s.total_debris_m3 = total_.value();
  s.removed_volume_m3 = removed_.value();
  s.held_debris_m3 = held.value();
  s.lost_debris_m3 = lost_.value();
  s.unwearable_debris_m3 = unwearable_.value();
  s.fragment_volume_m3 = fragment_volume_.value();
  s.fragment_debris_m3 = fragment_debris_.value();
  s.initial_volume_m3 = initial_volume_;
  s.live_volume_m3 = live.value();
  s.removed_elements = removed_elements_;
  s.fragment_elements = fragment_elements_;
  s.components = components_;
  s.holes = holes_;
  s.cavities = cavities_;
  s.euler_characteristic = chi_v_ - chi_e_ + chi_f_ - chi_t_;
  s.updates = updates_;
  s.stale_features = stale_;
  s.carry_limit_hits = carry_hits_;
  s.extrapolated_debris_m3 = extrapolated_.value();
  strategy_->add_stats(s);
  s.update_time_s = update_time_s_;
  return s;
}

// --- checkpoints ---------------------------------------------------------------------------------

void TetWall::save_state(StateWriter& w) const {
  w.section("tet_wall", kStateVersion);
  w(static_cast<int>(params_.mode), static_cast<uint64_t>(nodes_.size()), static_cast<uint64_t>(tets_.size()));
  w(static_cast<uint8_t>(joined_));
  state_fields(*this, w);
  strategy_->save_state(w);
}

void TetWall::load_state(StateReader& r) {
  const uint32_t version = r.section("tet_wall", kStateVersion, 5);
  const int mode = r.get<int>();
  const auto nn = r.get<uint64_t>(), nt = r.get<uint64_t>();
  const bool joined = version >= 6 && r.get<uint8_t>() != 0;   // 5: written before ends could be joined
  if (joined != joined_)
    throw std::runtime_error(std::string("checkpoint does not match the scene: its tet wall has its periodic ends ") +
                             (joined ? "joined" : "cut") + ", the scene's wall has them " +
                             (joined_ ? "joined" : "cut") + " (walls[].periodic_ends)");
  if (mode != static_cast<int>(params_.mode) || nn != nodes_.size() || nt != tets_.size())
    throw std::runtime_error("checkpoint does not match the scene: tet wall with " + std::to_string(nn) +
                             " nodes and " + std::to_string(nt) + " tets (mode " + std::to_string(mode) +
                             ") in the checkpoint, " + std::to_string(nodes_.size()) + " nodes and " +
                             std::to_string(tets_.size()) + " tets in the scene");
  state_fields(*this, r);
  strategy_->load_state(r);
  doomed_.assign(tets_.size(), 0);
  killed_.clear();
  visit_epoch_.assign(tets_.size(), 0);
  node_epoch_.assign(nodes_.size(), 0);
  epoch_ = 0;
}

}  // namespace tw
