// Topology of the tetrahedral wall as tets die: the Euler characteristic of the live solid, its
// components (labels), fragments that lose their anchor, through-holes, and the local update of
// the exposed surface.
//
// Removals in one update are processed one tet at a time ("stages"), in the order the cascade
// removed them; tets removed later in the same update still count as live until their stage.
// Every stage is then a single-tet removal, for which a purely local search is exact:
//
//   Pieces. Removing tet x from its component K leaves pieces that each touch x (K was
//   face-connected), so each piece contains one of x's live neighbours (the seeds, at most 4).
//   Breadth-first searches grow from the seeds in turn, one tet each, merging when they meet, until
//   at most one is still growing. The searches that ran dry are whole pieces; the one still growing
//   (if any) is the rest of K. Typically the seeds meet around x's edges after a few dozen tets and
//   nothing else happens; a search runs long only when x really cuts K, and then its cost is the
//   size of the piece cut off, which is usually the fragment being removed.
//
//   Anchoring. Each component label keeps its count of live tets, of live anchored tets and its
//   original volume. A dry piece knows its own counts; the rest of K has K's counts minus theirs.
//   With anchor faces, a piece without an anchored tet is a fragment; without anchor faces the
//   largest piece (by original volume) stays and the others are fragments. A fragment that is the
//   still-growing rest is searched to the end before it is removed.
//
//   Holes. holes = b1 of the live solid X = b0(X) - chi(X) + b2(X), chi = V - E + F - T over the
//   simplices of live tets (counts of live tets per node and edge say which are still there).
//   b2(X) counts cavities: the open space of removed tets is connected across a face whose two
//   tets are both removed (across an edge or a node only if every tet around it is removed, and
//   then also across faces), so its regions are the face-connected regions of removed tets, and a
//   region is a cavity unless it has a face on the mesh boundary. They are kept by a union-find
//   as tets die. In removal mode every removed tet is reached from outside through faces (debris
//   arrives through exposed faces and is carried through faces; fragments leave whole), so b2 = 0;
//   collapse mode can flatten and remove a tet all of whose faces are covered. b0(X) counts
//   parts through shared nodes: the face-connected labels, joined where two labels have live tets
//   at a common node (kept as a small list of touching label pairs, usually empty). Gluing at
//   pinches matters: X itself is the solid, and by Alexander duality b1(X) = b1 of the space
//   around it, so a hole is a loop in the removed-plus-outside space, i.e. a tunnel or a
//   through-hole. (Splitting pinches apart instead reports false holes wherever a pit's removed
//   tets wrap around a surface edge: the split opens a channel that is not there.) A plate starts
//   at chi = 1, holes = 0; a hole punched through it gives chi = 0, holes = 1.
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <stdexcept>
#include <string>

#include "core/boundaries.h"
#include "tet_wall.h"
#include "validity_checks.h"

namespace tw {

namespace {

int uf_find(int* parent, int i) {
  while (parent[i] != i) {
    parent[i] = parent[parent[i]];
    i = parent[i];
  }
  return i;
}

}  // namespace

void TetWall::node_labels(int v, std::vector<int>& out) const {
  out.clear();
  for (const int* p = node_tets_.begin(v); p != node_tets_.end(v); ++p)
    if (alive_[*p]) out.push_back(comp_[*p]);
  std::sort(out.begin(), out.end());
  out.erase(std::unique(out.begin(), out.end()), out.end());
}

void TetWall::touch_pairs(int v, int sign) {
  std::vector<int> labels;
  node_labels(v, labels);
  for (size_t i = 0; i < labels.size(); ++i)
    for (size_t j = i + 1; j < labels.size(); ++j) {
      const Touch key{labels[i], labels[j], 0};
      auto it = std::lower_bound(touches_.begin(), touches_.end(), key, [](const Touch& x, const Touch& y) {
        return x.a != y.a ? x.a < y.a : x.b < y.b;
      });
      if (it == touches_.end() || it->a != key.a || it->b != key.b) it = touches_.insert(it, key);
      it->nodes += sign;
      if (it->nodes == 0) touches_.erase(it);
    }
}

int64_t TetWall::solid_components() const {
  if (touches_.empty()) return components_;
  std::vector<int> ids;
  for (const Touch& t : touches_) {
    ids.push_back(t.a);
    ids.push_back(t.b);
  }
  std::sort(ids.begin(), ids.end());
  ids.erase(std::unique(ids.begin(), ids.end()), ids.end());
  std::vector<int> parent(ids.size());
  for (size_t i = 0; i < parent.size(); ++i) parent[i] = static_cast<int>(i);
  auto at = [&](int label) { return static_cast<int>(std::lower_bound(ids.begin(), ids.end(), label) - ids.begin()); };
  int64_t merges = 0;
  for (const Touch& t : touches_) {
    const int a = uf_find(parent.data(), at(t.a)), b = uf_find(parent.data(), at(t.b));
    if (a != b) {
      parent[std::max(a, b)] = std::min(a, b);
      ++merges;
    }
  }
  return components_ - merges;
}

void TetWall::init_topology() {
  const int n_nodes = node_count(), m = tet_count();
  tet_edges(tets_, n_nodes, edges_, tet_edges_);
  node_tets_ = node_tet_incidence(tets_, n_nodes);
  node_live_.assign(n_nodes, 0);
  edge_live_.assign(edges_.size(), 0);
  for (int t = 0; t < m; ++t) {
    for (int v : tets_[t]) ++node_live_[v];
    for (int e : tet_edges_[t]) ++edge_live_[e];
  }
  chi_v_ = n_nodes - std::count(node_live_.begin(), node_live_.end(), 0);
  chi_e_ = static_cast<int64_t>(edges_.size());
  chi_f_ = 0;
  for (int t = 0; t < m; ++t)
    for (int k = 0; k < 4; ++k) chi_f_ += (adj_[t][k] < 0 || adj_[t][k] > t);
  chi_t_ = m;
  node_epoch_.assign(n_nodes, 0);

  const int n = tet_components(adj_, {}, comp_);
  label_live_.assign(n, 0);
  label_anchor_.assign(n, 0);
  label_vol0_.assign(n, 0.0);
  for (int t = 0; t < m; ++t) {
    label_live_[comp_[t]] += 1;
    label_anchor_[comp_[t]] += anchored_[t];
    label_vol0_[comp_[t]] += vol0_[t];
  }
  if (has_anchor_) {
    for (int c = 0; c < n; ++c)
      if (label_anchor_[c] == 0) {
        const int first = static_cast<int>(std::find(comp_.begin(), comp_.end(), c) - comp_.begin());
        throw std::invalid_argument("tet wall: mesh part " + std::to_string(c) + " (" +
                                    std::to_string(label_live_[c]) + " tets, first tet " + std::to_string(first) +
                                    ") has no anchor face; put a face of every part in the 'anchor' group");
      }
  } else if (n > 1) {
    throw std::invalid_argument("tet wall: the mesh has " + std::to_string(n) +
                                " separate parts and no anchor faces; name the faces that hold it "
                                "with an 'anchor' physical surface group");
  }
  components_ = n;
  touches_.clear();
  for (int v = 0; v < n_nodes; ++v) touch_pairs(v, +1);
  dead_parent_.assign(m, -1);
  dead_outside_.assign(m, 0);
  cavities_ = 0;
  holes_ = count_holes();
}

int TetWall::dead_root(int t) {
  while (dead_parent_[t] != t) {
    dead_parent_[t] = dead_parent_[dead_parent_[t]];
    t = dead_parent_[t];
  }
  return t;
}

void TetWall::dead_join(int a, int b) {
  a = dead_root(a);
  b = dead_root(b);
  if (a == b) return;
  const int closed_before = !dead_outside_[a] + !dead_outside_[b];
  if (b < a) std::swap(a, b);
  dead_parent_[b] = a;
  dead_outside_[a] = dead_outside_[a] | dead_outside_[b];
  cavities_ += !dead_outside_[a] - closed_before;
}

void TetWall::label_add(int label, int64_t n, int64_t anchors, double vol0) {
  const int64_t before = label_live_[label];
  label_live_[label] += n;
  label_anchor_[label] += anchors;
  label_vol0_[label] += vol0;
  if (before == 0 && label_live_[label] > 0) ++components_;
  if (before > 0 && label_live_[label] == 0) {
    --components_;
    label_vol0_[label] = 0.0;  // drop rounding residue of a finished label
  }
}

void TetWall::kill(int t) {
  // Label touches: if t is the last live tet of its label at one of its nodes, that label stops
  // touching the other labels there.
  const int L = comp_[t];
  for (int v : tets_[t]) {
    bool other_label = false, same_label = false;
    for (const int* p = node_tets_.begin(v); p != node_tets_.end(v); ++p) {
      if (*p == t || !alive_[*p]) continue;
      (comp_[*p] == L ? same_label : other_label) = true;
    }
    if (other_label && !same_label) {
      touch_pairs(v, -1);
      alive_[t] = 0;
      touch_pairs(v, +1);
      alive_[t] = 1;
    }
  }
  alive_[t] = 0;
  chi_t_ -= 1;
  for (int k = 0; k < 4; ++k) {
    const int nb = adj_[t][k];
    if (nb < 0 || !alive_[nb]) chi_f_ -= 1;  // the face has no live tet left
  }
  for (int v : tets_[t])
    if (--node_live_[v] == 0) --chi_v_;
  for (int e : tet_edges_[t])
    if (--edge_live_[e] == 0) --chi_e_;
  label_add(L, -1, -static_cast<int64_t>(anchored_[t]), -vol0_[t]);
  // Its open space: a region of its own, joined to the removed neighbours' and to the outside.
  dead_parent_[t] = t;
  dead_outside_[t] = 0;
  ++cavities_;
  for (int k = 0; k < 4; ++k) {
    const int nb = adj_[t][k];
    if (nb < 0) {
      const int r = dead_root(t);
      if (!dead_outside_[r]) {
        dead_outside_[r] = 1;
        --cavities_;
      }
    } else if (!alive_[nb]) {
      dead_join(t, nb);
    }
  }
  killed_.push_back(t);
}

void TetWall::finalize(double time, const std::vector<int>& doomed) {
  const int64_t holes_before = holes_;
  int64_t cur = holes_before;
  // The tets that raised holes to each level above holes_before, and that lowered it to each level
  // below; a rise and a fall in the same update cancel.
  std::vector<int> opener, closer;
  for (int t : doomed) {
    if (!alive_[t]) continue;  // left with a fragment at an earlier stage
    kill(t);
    resolve_pieces(t, time);
    const int64_t h = count_holes();
    while (h > cur) {
      if (cur >= holes_before) opener.push_back(t);
      else if (!closer.empty()) closer.pop_back();
      ++cur;
    }
    while (h < cur) {
      --cur;
      if (cur >= holes_before) {
        if (!opener.empty()) opener.pop_back();
      } else {
        closer.push_back(t);
      }
    }
  }
  holes_ = cur;

  // A hole's place: the volume-weighted centroid of the tets removed in this update that are
  // face-connected (through removed tets) to the one that opened (or closed) it.
  if (!opener.empty() || !closer.empty()) {
    const uint32_t in_set = next_epoch();
    for (int t : killed_) visit_epoch_[t] = in_set;
    auto place = [&](int start, TetHoleEvent& ev) {
      const uint32_t seen = next_epoch();  // (a wrap here would only shrink the cluster)
      std::vector<int> stack{start};
      Vec3 c = Vec3::Zero();
      double vsum = 0.0;
      int64_t count = 0;
      visit_epoch_[start] = seen;
      while (!stack.empty()) {
        const int t = stack.back();
        stack.pop_back();
        c += vol0_[t] * centroid(t);
        vsum += vol0_[t];
        ++count;
        for (int nb : adj_[t])
          if (nb >= 0 && (visit_epoch_[nb] == in_set)) {
            visit_epoch_[nb] = seen;
            stack.push_back(nb);
          }
      }
      ev.time_s = time;
      ev.position = c / vsum;
      ev.elements = static_cast<int32_t>(std::min<int64_t>(count, INT32_MAX));
    };
    int level = static_cast<int>(holes_before);
    for (int start : closer) {
      TetHoleEvent ev;
      place(start, ev);
      ev.holes_after = --level;
      if (!open_holes_.empty()) {
        ev.number = open_holes_.back();
        open_holes_.pop_back();
      }
      hole_closings_.push_back(ev);
    }
    for (int start : opener) {
      TetHoleEvent ev;
      place(start, ev);
      ev.holes_after = ++level;
      ev.through = reaches_opposite_sides(start) ? 1 : 0;
      ev.number = ++hole_serial_;
      open_holes_.push_back(ev.number);
      hole_events_.push_back(ev);
    }
  }
  update_surface(killed_);
  for (int t : doomed) doomed_[t] = 0;
  killed_.clear();
}

namespace {
// Two boundary faces are the two sides of the wall when they are more than ~143 degrees apart and
// back to back (each lies behind the other, the material between them): a plate's top and bottom,
// a liner's face and back (180 degrees). A pit that wraps around an edge meets faces 90 degrees
// apart, and a channel bored sideways through a lifter bar opens on its two flanks, 120 degrees
// apart for 30-degree faces: both openings face the charge, so it is a tunnel, not a hole in the
// wall. The facing flanks of two neighbouring lifters are 165 degrees apart but face each other
// across the open gap between them: the same side of the liner.
constexpr double kOppositeCosine = -0.8;
// Only the removed space near the new loop counts, within this many element sizes (the opening
// element's) of it: on a curved wall the worn layer is one connected region, and once it spans
// more than 143 degrees of a mill's circumference its far ends face opposite ways, so a search of
// all of it would call every loop a through-hole. Six sizes reach across a plate a few elements
// thick (four elements through a 4 mm plate, 2.5 through a 30 mm liner plate).
constexpr double kThroughSearchElements = 6.0;
}  // namespace

bool TetWall::reaches_opposite_sides(int removed_tet) {
  // Only when a hole opens (a few times a run): a search of the face-connected removed tets near
  // it (kThroughSearchElements above), collecting the mesh-boundary faces they had, as meshed, and
  // looking for two that are the wall's two sides (kOppositeCosine above); a tunnel under the worn
  // face meets only the worn face's own faces. Pairs of the faces met: a few hundred at most.
  const uint32_t seen = next_epoch();
  std::vector<int> stack{removed_tet};
  visit_epoch_[removed_tet] = seen;
  std::vector<std::pair<Vec3, Vec3>> faces;   // (outward unit normal, centre) of each face met
  auto rest_centroid = [this](int t) {
    const Tet& e = tets_[t];
    return Vec3(0.25 * (nodes0_[e[0]] + nodes0_[e[1]] + nodes0_[e[2]] + nodes0_[e[3]]));
  };
  const Vec3 origin = rest_centroid(removed_tet);
  const double reach = kThroughSearchElements * std::cbrt(6.0 * vol0_[removed_tet]);   // a Kuhn tet: edge h
  const double reach2 = reach * reach;
  while (!stack.empty()) {
    const int u = stack.back();
    stack.pop_back();
    for (int k = 0; k < 4; ++k) {
      const int nb = adj_[u][k];
      if (nb >= 0) {
        if (!alive_[nb] && visit_epoch_[nb] != seen) {
          visit_epoch_[nb] = seen;
          if ((rest_centroid(nb) - origin).squaredNorm() <= reach2) stack.push_back(nb);
        }
        continue;
      }
      if (face_flags_[4 * u + k] & kPeriodicCut) continue;   // lies against its periodic image
      const Tet& e = tets_[u];
      // Positive tets: local face k's area vector points out (tet_mesh.h). The meshed
      // positions: a face collapse mode squeezed upright in a pit is still on the worn side.
      const Vec3 a = nodes0_[e[kTetFace[k][0]]], b = nodes0_[e[kTetFace[k][1]]], c = nodes0_[e[kTetFace[k][2]]];
      const Vec3 n = triangle_area_vector(a, b, c);
      const double len = n.norm();
      if (!(len > 0.0)) continue;
      const Vec3 dir = n / len, centre = (a + b + c) / 3.0;
      for (const auto& [d, x] : faces)
        if (d.dot(dir) < kOppositeCosine && (x - centre).dot(dir) < 0.0 && (centre - x).dot(d) < 0.0)
          return true;
      faces.emplace_back(dir, centre);
    }
  }
  return false;
}

int TetWall::mark_periodic_cut_faces(const Vec3& shift, double tolerance) {
  return mark_cut_pairs(periodic_face_pairs(shift, tolerance));
}

int TetWall::mark_cut_pairs(const std::vector<std::pair<int, int>>& pairs) {
  int marked = 0;
  for (const auto& [a, b] : pairs)
    for (int slot : {a, b})
      if (!(face_flags_[slot] & kPeriodicCut)) {
        face_flags_[slot] |= kPeriodicCut;
        ++marked;
      }
  return marked;
}

std::vector<std::pair<int, int>> TetWall::periodic_face_pairs(const Vec3& shift, double tolerance) const {
  if (!(tolerance > 0.0) || !shift.allFinite() || !(shift.norm() > tolerance))
    throw std::invalid_argument("tet wall: a periodic shift longer than its tolerance (> 0) is needed");
  // Each node's image across the boundary (as meshed), then the boundary faces whose three nodes'
  // images are the nodes of another boundary face.
  std::vector<int> image(nodes0_.size(), -1);
  for (const auto& [a, b] : translate_pairs(nodes0_, shift, tolerance)) image[a] = b;
  std::vector<std::pair<int, int>> pairs;
  const BoundaryIndex boundary = boundary_index();
  for (const auto& [nodes, slot] : boundary) {
    if (image[nodes[0]] < 0 || image[nodes[1]] < 0 || image[nodes[2]] < 0) continue;
    const int other = boundary_slot(boundary, image[nodes[0]], image[nodes[1]], image[nodes[2]]);
    if (other >= 0) pairs.emplace_back(slot, other);
  }
  return pairs;
}

int TetWall::periodic_cut_faces() const {
  int n = 0;
  for (uint8_t f : face_flags_) n += (f & kPeriodicCut) ? 1 : 0;
  return n;
}

void TetWall::resolve_pieces(int x, double time) {
  int seeds[4];
  int ns = 0;
  for (int nb : adj_[x])
    if (nb >= 0 && alive_[nb] && std::find(seeds, seeds + ns, nb) == seeds + ns) seeds[ns++] = nb;
  if (ns == 0) return;
  const int K = comp_[x];
  // One seed: one piece, the rest of K. It stays unless it lost its last anchor.
  if (ns == 1 && (!has_anchor_ || label_anchor_[K] > 0)) return;

  struct Group {
    int parent;
    std::vector<int> queue;  // every member, in visit order; [head, end) still to expand
    size_t head = 0;
    int64_t n = 0, anchors = 0;
    double vol0 = 0.0;
    bool dry = false;
  };
  next_epoch();
  std::vector<Group> g(ns);
  for (int i = 0; i < ns; ++i) {
    g[i].parent = i;
    g[i].queue.push_back(seeds[i]);
    g[i].n = 1;
    g[i].anchors = anchored_[seeds[i]];
    g[i].vol0 = vol0_[seeds[i]];
    visit_epoch_[seeds[i]] = epoch_;
    visit_group_[seeds[i]] = i;
  }
  auto root = [&](int i) {
    while (g[i].parent != i) i = g[i].parent;
    return i;
  };
  // Expands one tet of group a (a root that is not dry); absorbs groups it meets.
  auto expand = [&](int a) {
    Group& G = g[a];
    if (G.head == G.queue.size()) {
      G.dry = true;
      return;
    }
    const int t = G.queue[G.head++];
    for (int nb : adj_[t]) {
      if (nb < 0 || !alive_[nb]) continue;
      if (visit_epoch_[nb] != epoch_) {
        visit_epoch_[nb] = epoch_;
        visit_group_[nb] = a;
        G.queue.push_back(nb);
        G.n += 1;
        G.anchors += anchored_[nb];
        G.vol0 += vol0_[nb];
        continue;
      }
      const int b = root(visit_group_[nb]);
      if (b == a) continue;
      // A dry group is a whole piece, so nothing outside it can reach it.
      if (g[b].dry) throw std::logic_error("tet wall: piece search reached a finished piece");
      Group& B = g[b];
      // Members of B keep their visit_group_ (B's index); root() forwards them to a. B's
      // unexpanded tail is appended behind a's, so a expands it too.
      std::vector<int> merged;
      merged.reserve(G.queue.size() + B.queue.size());
      merged.insert(merged.end(), G.queue.begin(), G.queue.begin() + G.head);
      merged.insert(merged.end(), B.queue.begin(), B.queue.begin() + B.head);
      const size_t head = merged.size();
      merged.insert(merged.end(), G.queue.begin() + G.head, G.queue.end());
      merged.insert(merged.end(), B.queue.begin() + B.head, B.queue.end());
      G.queue.swap(merged);
      G.head = head;
      G.n += B.n;
      G.anchors += B.anchors;
      G.vol0 += B.vol0;
      B.parent = a;
      B.queue.clear();
      B.queue.shrink_to_fit();
    }
  };
  auto growing = [&]() {
    int count = 0;
    for (int i = 0; i < ns; ++i) count += (g[i].parent == i && !g[i].dry);
    return count;
  };
  while (growing() > 1)
    for (int i = 0; i < ns; ++i)
      if (g[i].parent == i && !g[i].dry) expand(i);

  int rest = -1;  // the still-growing group: part of the rest of K
  std::vector<int> dry;
  for (int i = 0; i < ns; ++i)
    if (g[i].parent == i) (g[i].dry ? dry.push_back(i) : void(rest = i));

  // Classify. The rest's totals are K's minus the dry pieces'.
  std::vector<uint8_t> fragment(ns, 0);
  bool rest_fragment = false;
  if (has_anchor_) {
    int64_t rest_anchors = label_anchor_[K];
    for (int i : dry) {
      rest_anchors -= g[i].anchors;
      fragment[i] = g[i].anchors == 0;
    }
    rest_fragment = rest >= 0 && rest_anchors == 0;
  } else {
    double rest_vol = label_vol0_[K];
    for (int i : dry) rest_vol -= g[i].vol0;
    // The largest piece stays; ties keep the rest (then the lowest seed).
    int keep = rest;
    double best = rest >= 0 ? rest_vol : -1.0;
    for (int i : dry)
      if (g[i].vol0 > best) {
        best = g[i].vol0;
        keep = i;
      }
    for (int i : dry) fragment[i] = i != keep;
    rest_fragment = rest >= 0 && keep != rest;
  }
  if (rest_fragment) {
    while (!g[rest].dry) expand(rest);
    fragment[rest] = 1;
    dry.push_back(rest);
    rest = -1;
  }
  // Dry pieces that stay become components of their own; fragments leave.
  for (int i : dry) {
    if (fragment[i]) continue;
    const int L = static_cast<int>(label_live_.size());
    label_live_.push_back(0);
    label_anchor_.push_back(0);
    label_vol0_.push_back(0.0);
    // The piece's nodes: their label pairs before and after it takes the new label.
    next_epoch();
    std::vector<int> piece_nodes;
    for (int t : g[i].queue)
      for (int v : tets_[t])
        if (node_epoch_[v] != epoch_) {
          node_epoch_[v] = epoch_;
          piece_nodes.push_back(v);
        }
    for (int v : piece_nodes) touch_pairs(v, -1);
    for (int t : g[i].queue) comp_[t] = L;
    for (int v : piece_nodes) touch_pairs(v, +1);
    label_add(K, -g[i].n, -g[i].anchors, -g[i].vol0);
    label_add(L, g[i].n, g[i].anchors, g[i].vol0);
  }
  for (int i : dry)
    if (fragment[i]) remove_fragment(g[i].queue, time);
}

void TetWall::remove_fragment(const std::vector<int>& members, double time) {
  TetFragmentEvent ev;
  ev.time_s = time;
  Vec3 c = Vec3::Zero();
  for (int t : members) {
    if (!alive_[t]) continue;
    if (doomed_[t]) {  // worn away later in this update: its volume is already booked as removed
      kill(t);
      continue;
    }
    double held = debris_[t];
    debris_[t] = 0.0;
    strategy_->take_pending_of(t, held);
    ev.volume_m3 += vol_[t];
    ev.debris_m3 += held;
    c += vol_[t] * centroid(t);
    ++ev.elements;
    fragment_volume_.add(vol_[t]);
    fragment_debris_.add(held);
    ++fragment_elements_;
    kill(t);
  }
  if (ev.elements > 0) {
    ev.centroid = c / ev.volume_m3;
    fragments_.push_back(ev);
  }
}

void TetWall::update_surface(const std::vector<int>& killed) {
  for (int t : killed)
    for (int k = 0; k < 4; ++k) {
      const int id = face_tri_[4 * t + k];
      if (id < 0) continue;
      mesh_.remove_triangle(id);
      tri_face_[id] = -1;
      face_tri_[4 * t + k] = -1;
    }
  for (int t : killed)
    for (int k = 0; k < 4; ++k) {
      const Across nb = across(t, k);   // with joined ends, also the tet across the seam
      if (nb.tet < 0 || !alive_[nb.tet]) continue;
      const int slot = 4 * nb.tet + nb.face;
      if (face_tri_[slot] >= 0) continue;
      const int id = mesh_.add_triangle(tet_face(tets_[nb.tet], nb.face));
      if (id >= static_cast<int>(tri_face_.size())) tri_face_.resize(id + 1, -1);
      tri_face_[id] = slot;
      face_tri_[slot] = id;
      if (record_added_triangles_) added_triangles_.push_back(id);
    }
}

std::string TetWall::verify(bool embedding) const {
  std::string bad;
  auto note = [&](const std::string& s) {
    if (bad.size() < 2000) bad += s + "; ";
  };
  // Exposed surface.
  int exposed = 0;
  for (int t = 0; t < tet_count(); ++t)
    for (int k = 0; k < 4; ++k) {
      const int nb = across(t, k).tet;
      const bool should = alive_[t] && (nb < 0 || !alive_[nb]);
      const int id = face_tri_[4 * t + k];
      if (!should) {
        if (id >= 0) note("face " + std::to_string(4 * t + k) + " has a triangle but is not exposed");
        continue;
      }
      ++exposed;
      if (id < 0 || id >= mesh_.triangle_slots() || !mesh_.alive(id)) {
        note("exposed face " + std::to_string(4 * t + k) + " has no live triangle");
        continue;
      }
      if (mesh_.triangle(id) != tet_face(tets_[t], k)) note("triangle " + std::to_string(id) + " is not its face");
      if (tri_face_[id] != 4 * t + k) note("triangle " + std::to_string(id) + " maps to another face");
    }
  if (exposed != mesh_.live_triangle_count())
    note("exposed faces " + std::to_string(exposed) + " != live triangles " +
         std::to_string(mesh_.live_triangle_count()));
  for (int v = 0; v < node_count(); ++v)
    if (mesh_.vertex(v) != nodes_[v]) {
      note("surface vertex " + std::to_string(v) + " differs from its node");
      break;
    }
  // Volumes.
  for (int t = 0; t < tet_count(); ++t) {
    const Tet& e = tets_[t];
    const double v = tet_signed_volume(nodes_[e[0]], nodes_[e[1]], nodes_[e[2]], nodes_[e[3]]);
    if (alive_[t] && std::abs(v - vol_[t]) > 1e-12 * vol0_[t]) {
      note("tet " + std::to_string(t) + " volume out of date");
      break;
    }
  }
  // Topology from scratch: simplices of live tets, and parts of X through shared nodes.
  std::vector<uint8_t> node_used(node_count(), 0), edge_used(edges_.size(), 0);
  int64_t f = 0, tt = 0;
  std::vector<int> parent(tet_count());
  for (int t = 0; t < tet_count(); ++t) parent[t] = t;
  std::vector<int> first_at(node_count(), -1);
  int64_t joins = 0;
  for (int t = 0; t < tet_count(); ++t) {
    if (!alive_[t]) continue;
    ++tt;
    for (int v : tets_[t]) {
      node_used[v] = 1;
      if (first_at[v] < 0) first_at[v] = t;
      const int a = uf_find(parent.data(), t), b = uf_find(parent.data(), first_at[v]);
      if (a != b) {
        parent[std::max(a, b)] = std::min(a, b);
        ++joins;
      }
    }
    for (int e : tet_edges_[t]) edge_used[e] = 1;
    for (int k = 0; k < 4; ++k) {
      const int nb = adj_[t][k];
      f += (nb < 0 || !alive_[nb] || nb > t);
    }
  }
  const int64_t v = std::count(node_used.begin(), node_used.end(), 1);
  const int64_t e = std::count(edge_used.begin(), edge_used.end(), 1);
  if (v != chi_v_ || e != chi_e_ || f != chi_f_ || tt != chi_t_)
    note("Euler terms (V,E,F,T) = (" + std::to_string(v) + "," + std::to_string(e) + "," + std::to_string(f) +
         "," + std::to_string(tt) + ") kept as (" + std::to_string(chi_v_) + "," + std::to_string(chi_e_) + "," +
         std::to_string(chi_f_) + "," + std::to_string(chi_t_) + ")");
  const int64_t solid = tt - joins;
  if (solid != solid_components())
    note("parts through shared nodes " + std::to_string(solid) + " kept as " + std::to_string(solid_components()));
  // Cavities from scratch: removed tets not reached from the mesh boundary through removed tets.
  int64_t cavities = 0;
  {
    std::vector<uint8_t> seen(tet_count(), 0);
    std::vector<int> stack;
    auto flood = [&](int start) {
      seen[start] = 1;
      stack.push_back(start);
      while (!stack.empty()) {
        const int t = stack.back();
        stack.pop_back();
        for (int nb : adj_[t])
          if (nb >= 0 && !alive_[nb] && !seen[nb]) {
            seen[nb] = 1;
            stack.push_back(nb);
          }
      }
    };
    for (int t = 0; t < tet_count(); ++t)
      if (!alive_[t] && !seen[t] && std::find(adj_[t].begin(), adj_[t].end(), -1) != adj_[t].end()) flood(t);
    for (int t = 0; t < tet_count(); ++t)
      if (!alive_[t] && !seen[t]) {
        ++cavities;
        flood(t);
      }
  }
  if (cavities != cavities_) note("cavities " + std::to_string(cavities) + " kept as " + std::to_string(cavities_));
  if (holes_ != solid - (v - e + f - tt) + cavities) note("holes out of date");
  std::vector<int> comp;
  const int n = tet_components(adj_, alive_, comp);
  if (n != components_) note("components " + std::to_string(n) + " kept as " + std::to_string(components_));
  std::vector<int> label_of(n, -2), count(n, 0), anchors(n, 0);
  for (int t = 0; t < tet_count(); ++t) {
    if (!alive_[t]) continue;
    const int c = comp[t];
    ++count[c];
    anchors[c] += anchored_[t];
    if (label_of[c] == -2) label_of[c] = comp_[t];
    else if (label_of[c] != comp_[t]) note("component " + std::to_string(c) + " has two labels");
  }
  for (int c = 0; c < n; ++c) {
    const int L = label_of[c];
    if (L < 0) continue;
    if (label_live_[L] != count[c] || label_anchor_[L] != anchors[c])
      note("label " + std::to_string(L) + " counts out of date");
    if (has_anchor_ && anchors[c] == 0) note("component " + std::to_string(c) + " is not anchored");
  }
  // The exposed surface is embedded: no two triangles intersect beyond what they share.
  if (embedding) {
    std::vector<Vec3i> tris;
    std::vector<int> ids;
    mesh_.live_triangles(tris, ids);
    if (count_soup_intersections(nodes_, tris, static_cast<int>(tris.size()), 1) > 0)
      note("the exposed surface intersects itself");
  }
  return bad;
}

}  // namespace tw
