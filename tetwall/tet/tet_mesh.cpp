#include "tet_mesh.h"

#include <algorithm>
#include <numeric>
#include <stdexcept>
#include <string>

namespace tw {

namespace {

// A face (or edge) with its nodes sorted, so equal node sets compare equal, plus where it came from.
struct FaceRecord {
  int a, b, c;
  int slot;  // 4 * tet + local face
  bool operator<(const FaceRecord& o) const {
    if (a != o.a) return a < o.a;
    if (b != o.b) return b < o.b;
    if (c != o.c) return c < o.c;
    return slot < o.slot;
  }
  bool same_face(const FaceRecord& o) const { return a == o.a && b == o.b && c == o.c; }
};

FaceRecord sorted_face(const Tet& t, int k, int slot) {
  int v[3] = {t[kTetFace[k][0]], t[kTetFace[k][1]], t[kTetFace[k][2]]};
  std::sort(v, v + 3);
  return {v[0], v[1], v[2], slot};
}

}  // namespace

std::vector<double> tet_volumes(const std::vector<Vec3>& nodes, const std::vector<Tet>& tets) {
  std::vector<double> v(tets.size());
  for (size_t t = 0; t < tets.size(); ++t) {
    const Tet& e = tets[t];
    v[t] = tet_signed_volume(nodes[e[0]], nodes[e[1]], nodes[e[2]], nodes[e[3]]);
  }
  return v;
}

void check_tet_indices(const std::vector<Tet>& tets, int n_nodes) {
  for (size_t t = 0; t < tets.size(); ++t) {
    const Tet& e = tets[t];
    for (int i = 0; i < 4; ++i) {
      if (e[i] < 0 || e[i] >= n_nodes)
        throw std::invalid_argument("tet " + std::to_string(t) + " uses node " + std::to_string(e[i]) +
                                    ", outside [0, " + std::to_string(n_nodes) + ")");
      for (int j = 0; j < i; ++j)
        if (e[i] == e[j])
          throw std::invalid_argument("tet " + std::to_string(t) + " repeats node " + std::to_string(e[i]));
    }
  }
}

std::vector<std::array<int, 4>> tet_face_adjacency(const std::vector<Tet>& tets, int n_nodes) {
  const int m = static_cast<int>(tets.size());
  std::vector<FaceRecord> rec;
  rec.reserve(4 * static_cast<size_t>(m));
  for (int t = 0; t < m; ++t)
    for (int k = 0; k < 4; ++k) rec.push_back(sorted_face(tets[t], k, 4 * t + k));
  std::sort(rec.begin(), rec.end());
  std::vector<std::array<int, 4>> adj(m, {-1, -1, -1, -1});
  for (size_t i = 0; i < rec.size();) {
    size_t j = i + 1;
    while (j < rec.size() && rec[j].same_face(rec[i])) ++j;
    if (j - i > 2)
      throw std::invalid_argument("face (" + std::to_string(rec[i].a) + ", " + std::to_string(rec[i].b) +
                                  ", " + std::to_string(rec[i].c) + ") is shared by " +
                                  std::to_string(j - i) + " tets; a conforming mesh shares a face "
                                  "between at most two");
    if (j - i == 2) {
      const int s0 = rec[i].slot, s1 = rec[i + 1].slot;
      adj[s0 / 4][s0 % 4] = s1 / 4;
      adj[s1 / 4][s1 % 4] = s0 / 4;
    }
    i = j;
  }
  return adj;
}

BoundaryFaces tet_boundary_faces(const std::vector<Tet>& tets,
                                 const std::vector<std::array<int, 4>>& adjacency) {
  BoundaryFaces b;
  for (size_t t = 0; t < tets.size(); ++t)
    for (int k = 0; k < 4; ++k)
      if (adjacency[t][k] < 0) {
        b.faces.push_back(tet_face(tets[t], k));
        b.owner.push_back(static_cast<int>(t));
        b.local_face.push_back(static_cast<int8_t>(k));
      }
  return b;
}

int tet_components(const std::vector<std::array<int, 4>>& adjacency, const std::vector<uint8_t>& live,
                   std::vector<int>& comp) {
  const int m = static_cast<int>(adjacency.size());
  auto is_live = [&](int t) { return live.empty() || live[t] != 0; };
  comp.assign(m, -1);
  int n = 0;
  std::vector<int> stack;
  for (int s = 0; s < m; ++s) {
    if (!is_live(s) || comp[s] >= 0) continue;
    comp[s] = n;
    stack.push_back(s);
    while (!stack.empty()) {
      const int t = stack.back();
      stack.pop_back();
      for (int nb : adjacency[t])
        if (nb >= 0 && is_live(nb) && comp[nb] < 0) {
          comp[nb] = n;
          stack.push_back(nb);
        }
    }
    ++n;
  }
  return n;
}

void tet_edges(const std::vector<Tet>& tets, int n_nodes, std::vector<std::array<int, 2>>& edges,
               std::vector<std::array<int, 6>>& tet_edge_ids) {
  struct EdgeRecord {
    int a, b, slot;  // slot = 6 * tet + local edge
  };
  const size_t m = tets.size();
  std::vector<EdgeRecord> rec;
  rec.reserve(6 * m);
  for (size_t t = 0; t < m; ++t)
    for (int e = 0; e < 6; ++e) {
      int a = tets[t][kTetEdge[e][0]], b = tets[t][kTetEdge[e][1]];
      if (a > b) std::swap(a, b);
      rec.push_back({a, b, static_cast<int>(6 * t + e)});
    }
  std::sort(rec.begin(), rec.end(), [](const EdgeRecord& x, const EdgeRecord& y) {
    if (x.a != y.a) return x.a < y.a;
    if (x.b != y.b) return x.b < y.b;
    return x.slot < y.slot;
  });
  edges.clear();
  tet_edge_ids.assign(m, {});
  for (size_t i = 0; i < rec.size();) {
    const int id = static_cast<int>(edges.size());
    edges.push_back({rec[i].a, rec[i].b});
    size_t j = i;
    for (; j < rec.size() && rec[j].a == rec[i].a && rec[j].b == rec[i].b; ++j)
      tet_edge_ids[rec[j].slot / 6][rec[j].slot % 6] = id;
    i = j;
  }
}

Incidence node_tet_incidence(const std::vector<Tet>& tets, int n_nodes) {
  Incidence inc;
  inc.offsets.assign(n_nodes + 1, 0);
  for (const Tet& t : tets)
    for (int v : t) ++inc.offsets[v + 1];
  std::partial_sum(inc.offsets.begin(), inc.offsets.end(), inc.offsets.begin());
  inc.list.resize(inc.offsets.back());
  std::vector<int> fill(inc.offsets.begin(), inc.offsets.end() - 1);
  for (size_t t = 0; t < tets.size(); ++t)
    for (int v : tets[t]) inc.list[fill[v]++] = static_cast<int>(t);  // ascending: t increases
  return inc;
}

Incidence edge_tet_incidence(const std::vector<std::array<int, 6>>& tet_edge_ids, int n_edges) {
  Incidence inc;
  inc.offsets.assign(n_edges + 1, 0);
  for (const auto& es : tet_edge_ids)
    for (int e : es) ++inc.offsets[e + 1];
  std::partial_sum(inc.offsets.begin(), inc.offsets.end(), inc.offsets.begin());
  inc.list.resize(inc.offsets.back());
  std::vector<int> fill(inc.offsets.begin(), inc.offsets.end() - 1);
  for (size_t t = 0; t < tet_edge_ids.size(); ++t)
    for (int e : tet_edge_ids[t]) inc.list[fill[e]++] = static_cast<int>(t);
  return inc;
}

}  // namespace tw
