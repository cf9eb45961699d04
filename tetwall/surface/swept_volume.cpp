#include "swept_volume.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace tw {

VertexTriangles build_vertex_triangles(int vertex_count, const std::vector<Vec3i>& triangles) {
  VertexTriangles a;
  a.offset.assign(static_cast<size_t>(vertex_count) + 1, 0);
  for (size_t t = 0; t < triangles.size(); ++t)
    for (int k = 0; k < 3; ++k) {
      const int v = triangles[t][k];
      if (v < 0 || v >= vertex_count)
        throw std::invalid_argument("triangle " + std::to_string(t) + " names vertex " + std::to_string(v) +
                                    ", outside [0, " + std::to_string(vertex_count) + ")");
      ++a.offset[v + 1];
    }
  for (int v = 0; v < vertex_count; ++v) a.offset[v + 1] += a.offset[v];
  a.tri.resize(a.offset.back());
  std::vector<int> fill(a.offset.begin(), a.offset.end() - 1);
  // Triangles in ascending order, so every row comes out ascending without a sort.
  for (size_t t = 0; t < triangles.size(); ++t)
    for (int k = 0; k < 3; ++k) a.tri[fill[triangles[t][k]]++] = static_cast<int>(t);
  return a;
}

void incident_triangles(const VertexTriangles& adjacency, const std::vector<int>& vertices,
                        std::vector<int>& out) {
  out.clear();
  for (int v : vertices) out.insert(out.end(), adjacency.begin(v), adjacency.end(v));
  std::sort(out.begin(), out.end());
  out.erase(std::unique(out.begin(), out.end()), out.end());
}

void incident_triangles(const VertexTriangles& adjacency, const std::vector<int>& vertices,
                        IdMarks& mark, std::vector<int>& out, bool ascending) {
  out.clear();
  // The vertices' rows are scattered (one patch per contact): a few rows ahead are prefetched.
  constexpr size_t ahead = 4;
  for (size_t k = 0; k < std::min(ahead, vertices.size()); ++k) __builtin_prefetch(adjacency.begin(vertices[k]));
  for (size_t k = 0; k < vertices.size(); ++k) {
    const int v = vertices[k];
    if (k + ahead < vertices.size()) __builtin_prefetch(adjacency.begin(vertices[k + ahead]));
    for (const int* t = adjacency.begin(v); t != adjacency.end(v); ++t)
      if (mark.insert(*t)) out.push_back(*t);
  }
  if (ascending) {
    sort_unique(out, mark);   // the marks are still set: sort_unique clears them
  } else {
    for (int t : out) mark.erase(t);
  }
}

double SweptCubic::magnitude(double s) const {
  return std::abs(c1 * s) + std::abs(c2 * s * s) + std::abs(c3 * s * s * s);
}

namespace {

// Local corner indices of a triangle in the order its vertices move (ascending global id; a
// triangle's three ids differ). Three compare-exchanges: this runs for every triangle of every
// evaluation.
void move_order(const int id[3], int order[3]) {
  order[0] = 0, order[1] = 1, order[2] = 2;
  auto exchange = [&](int p, int q) {
    if (id[order[q]] < id[order[p]]) std::swap(order[p], order[q]);
  };
  exchange(0, 1);
  exchange(1, 2);
  exchange(0, 1);
}

}  // namespace

double triangle_swept_signed(const Vec3 p[3], const Vec3 d[3], const int id[3]) {
  int order[3];
  move_order(id, order);
  // The tetrahedron of stage k is det(q1 - q0, q2 - q0, (q_m + d_m) - q0) / 6 with q the current
  // corners; q_m is a corner, so this is exactly (q1 - q0) x (q2 - q0) . d_m / 6. Written that way
  // the edges are original edges plus displacement differences and d_m enters directly: no
  // cancellation between a position (~1 m) and a displacement (~1e-12 m), which would lose
  // eps |x| / |d| of relative accuracy.
  const Vec3 a0 = p[1] - p[0], b0 = p[2] - p[0];
  Vec3 u[3] = {Vec3::Zero(), Vec3::Zero(), Vec3::Zero()};
  double v = 0.0;
  for (int k = 0; k < 3; ++k) {
    const int m = order[k];
    v += cross(a0 + (u[1] - u[0]), b0 + (u[2] - u[0])).dot(d[m]);
    u[m] = d[m];
  }
  return -v / 6.0;  // into the wall = against the outward normal = positive
}

SweptCubic triangle_swept_cubic(const Vec3 p[3], const Vec3 d[3], const int id[3]) {
  int order[3];
  move_order(id, order);
  const int m0 = order[0], m1 = order[1], m2 = order[2];
  const Vec3 a0 = p[1] - p[0], b0 = p[2] - p[0];
  const Vec3 n0 = a0.cross(b0);
  // Corners at stage k are p + s u (u: the displacements of the corners moved before), so the edge
  // vectors are a0 + s a1, b0 + s b1 and the normal N(s) = a0 x b0 + s (a0 x b1 + a1 x b0) +
  // s^2 a1 x b1; the tetrahedron is s d_m . N(s) / 6. At stage 0 nothing has moved (a1 = b1 = 0);
  // at stage 1 one corner has, so a1 and b1 are equal or one of them is zero and a1 x b1 is exactly
  // zero. Those terms add exactly +-0 to sums that start at +0, so they are left out: the
  // coefficients are bit for bit those of the full three-stage expansion (the tests compare it).
  SweptCubic c;
  c.c1 += d[m0].dot(n0);
  Vec3 u[3] = {Vec3::Zero(), Vec3::Zero(), Vec3::Zero()};  // displacement of corners already moved
  u[m0] = d[m0];
  {
    const Vec3 a1 = u[1] - u[0], b1 = u[2] - u[0];
    c.c1 += d[m1].dot(n0);
    c.c2 += d[m1].dot(a0.cross(b1) + a1.cross(b0));
  }
  u[m1] = d[m1];
  {
    const Vec3 a1 = u[1] - u[0], b1 = u[2] - u[0];
    c.c1 += d[m2].dot(n0);
    c.c2 += d[m2].dot(a0.cross(b1) + a1.cross(b0));
    c.c3 += d[m2].dot(a1.cross(b1));
  }
  c.c1 /= -6.0, c.c2 /= -6.0, c.c3 /= -6.0;
  return c;
}

namespace {

void corners(const std::vector<Vec3>& vertices, const std::vector<Vec3>& displacement, const Vec3i& t,
             Vec3 p[3], Vec3 d[3], int id[3]) {
  for (int k = 0; k < 3; ++k) {
    id[k] = t[k];
    p[k] = vertices[t[k]];
    d[k] = displacement[t[k]];
  }
}

std::vector<int> all_indices(size_t n) {
  std::vector<int> v(n);
  for (size_t i = 0; i < n; ++i) v[i] = static_cast<int>(i);
  return v;
}

}  // namespace

double swept_volume_signed(const std::vector<Vec3>& vertices, const std::vector<Vec3i>& triangles,
                           const std::vector<Vec3>& displacement, const std::vector<int>& subset,
                           int64_t* triangles_visited) {
  double v = 0.0;
  Vec3 p[3], d[3];
  int id[3];
  for (int t : subset) {
    corners(vertices, displacement, triangles[t], p, d, id);
    v += triangle_swept_signed(p, d, id);
  }
  if (triangles_visited) *triangles_visited += static_cast<int64_t>(subset.size());
  return v;
}

namespace {

// The cubic over `subset`: ids(i) gives the i-th triangle's three vertex ids, corners(i, ids) its
// three corners (from the arrays, or from a contact mesh's records).
template <class Ids, class Corners>
SweptCubic cubic_over(const std::vector<int>& subset, const std::vector<Vec3>& displacement, Ids&& ids,
                      Corners&& corners, int64_t* triangles_visited) {
  // Sums in registers (the result's memory would carry a store and a load from one triangle to
  // the next), in the same order as adding to c term by term.
  double c1 = 0.0, c2 = 0.0, c3 = 0.0;
  const size_t n = subset.size();
  for (size_t i = 0; i < n; ++i) {
    const int* id = ids(i);
    const Vec3 &d0 = displacement[id[0]], &d1 = displacement[id[1]], &d2 = displacement[id[2]];
    const bool m0 = d0 != Vec3::Zero(), m1 = d1 != Vec3::Zero(), m2 = d2 != Vec3::Zero();
    const int moving = m0 + m1 + m2;
    if (moving == 0) continue;
    const TriangleCorners& g = corners(i, id);
    // Most triangles at the rim of a moved patch have one moving corner. Its cubic is linear:
    // every second- and third-order term has a zero factor, and so do the stationary corners'
    // first-order terms, so the full expansion is d_m . n0 / -6 plus exact zeros (which cannot
    // change a sum that starts at +0). The same bits, without the expansion.
    if (moving == 1) {
      const Vec3& dm = m0 ? d0 : (m1 ? d1 : d2);
      const Vec3 a0 = g.b - g.a, b0 = g.c - g.a;
      c1 += dm.dot(a0.cross(b0)) / -6.0;
      continue;
    }
    const Vec3 p[3] = {g.a, g.b, g.c}, d[3] = {d0, d1, d2};
    const SweptCubic ct = triangle_swept_cubic(p, d, id);
    c1 += ct.c1, c2 += ct.c2, c3 += ct.c3;
  }
  if (triangles_visited) *triangles_visited += static_cast<int64_t>(n);
  SweptCubic c;
  c.c1 = c1, c.c2 = c2, c.c3 = c3;
  return c;
}

}  // namespace

SweptCubic swept_volume_cubic(const std::vector<Vec3>& vertices, const std::vector<Vec3i>& triangles,
                              const std::vector<Vec3>& displacement, const std::vector<int>& subset,
                              int64_t* triangles_visited) {
  // The triangles lie scattered over the wall (one patch per contact): a few ahead are prefetched.
  constexpr size_t ahead = 8;
  const size_t n = subset.size();
  TriangleCorners g;
  return cubic_over(
      subset, displacement,
      [&](size_t i) {
        if (i + ahead < n) __builtin_prefetch(&triangles[subset[i + ahead]]);
        return triangles[subset[i]].data();
      },
      [&](size_t, const int* id) -> const TriangleCorners& {
        g.a = vertices[id[0]], g.b = vertices[id[1]], g.c = vertices[id[2]];
        return g;
      },
      triangles_visited);
}

SweptCubic swept_volume_cubic(const TriangleMesh& mesh, const std::vector<Vec3>& displacement,
                              const std::vector<int>& subset, int64_t* triangles_visited) {
  // A record holds the triangle's ids and corners together (two cache lines, which the mesh's
  // update of the same triangles reads next), where the arrays give four scattered rows.
  constexpr size_t ahead = 8;
  const size_t n = subset.size();
  return cubic_over(
      subset, displacement,
      [&](size_t i) {
        if (i + ahead < n) {
          const char* next = reinterpret_cast<const char*>(&mesh.corners(subset[i + ahead]));
          __builtin_prefetch(next);
          __builtin_prefetch(next + 64);
        }
        return mesh.corner_ids(subset[i]);
      },
      [&](size_t i, const int*) -> const TriangleCorners& { return mesh.corners(subset[i]); }, triangles_visited);
}

double swept_volume_abs_thesis(const std::vector<Vec3>& vertices, const std::vector<Vec3i>& triangles,
                               const VertexTriangles& adjacency, const std::vector<Vec3>& displacement,
                               const std::vector<int>& moved, int64_t* triangles_visited) {
  // Listing D.2 works on a copy of the vertices that is updated as the loop goes; here a corner's
  // current position is computed on the fly: vertex a has moved already exactly when a < i.
  auto current = [&](int a, int i) -> Vec3 { return a < i ? Vec3(vertices[a] + displacement[a]) : vertices[a]; };
  double total = 0.0;
  int64_t visited = 0;
  for (int i : moved) {
    const Vec3 moved_i = vertices[i] + displacement[i];
    for (const int* t = adjacency.begin(i); t != adjacency.end(i); ++t) {
      const Vec3i& tri = triangles[*t];
      total += tet_volume_abs(current(tri[0], i), current(tri[1], i), current(tri[2], i), moved_i);
    }
    visited += adjacency.count(i);
  }
  if (triangles_visited) *triangles_visited += visited;
  return total;
}

void ThesisSweep::prepare(const std::vector<Vec3>& vertices, const std::vector<Vec3i>& triangles,
                          const VertexTriangles& adjacency, const std::vector<int>& moved, uint64_t connectivity_id) {
  if (point_.size() < 2 * vertices.size()) point_.resize(2 * vertices.size());
  if (connectivity_id != 0 && connectivity_id == connectivity_id_ && moved == moved_) {
    for (int v : corners_) point_[2 * v] = vertices[v];
    for (size_t k = 0; k < nfixed_; ++k) set_base(fixed_[k], tets_[fixed_[k].slot]);  // corners moved since
    return;
  }
  connectivity_id_ = connectivity_id;
  moved_.assign(moved.begin(), moved.end());
  if (mark_.size() < vertices.size()) mark_.resize(vertices.size(), 0);
  corners_.clear();
  size_t n = 0;
  for (int i : moved) {
    mark_[i] = 1;
    n += static_cast<size_t>(adjacency.count(i));
  }
  tets_.resize(n);
  vol_.resize(n);
  if (fixed_.size() < n) fixed_.resize(n), moving_.resize(n);
  nfixed_ = nmoving_ = 0;
  // swept_volume_abs_thesis's loop: a moved vertex a's corner is displaced exactly when a < i.
  // The moved vertices lie scattered over the wall (one patch per contact) and their triangles and
  // corners are rarely in cache: the next vertex's triangles are prefetched while this one's are
  // listed.
  Tet* out = tets_.data();
  for (size_t m = 0; m < moved.size(); ++m) {
    const int i = moved[m];
    if (m + 1 < moved.size())
      for (const int* t = adjacency.begin(moved[m + 1]); t != adjacency.end(moved[m + 1]); ++t)
        __builtin_prefetch(&triangles[*t]);
    for (const int* t = adjacency.begin(i); t != adjacency.end(i); ++t, ++out) {
      const Vec3i& tri = triangles[*t];
      for (int k = 0; k < 3; ++k) {
        const int a = tri[k];
        if (!(mark_[a] & 2)) {
          mark_[a] |= 2;
          corners_.push_back(a);
          point_[2 * a] = vertices[a];
        }
        out->corner[k] = 2 * a + ((a < i) & mark_[a]);
      }
      out->apex = 2 * i + 1;
      const int32_t slot = static_cast<int32_t>(out - tets_.data());
      if ((out->corner[0] | out->corner[1] | out->corner[2]) & 1) {
        moving_[nmoving_++] = slot;
        continue;
      }
      FixedBase& f = fixed_[nfixed_++];
      set_base(f, *out);
      f.apex = out->apex;
      f.slot = slot;
    }
  }
  for (int v : corners_) mark_[v] = 0;
  for (int i : moved) mark_[i] = 0;
}

double ThesisSweep::abs_volume(const std::vector<Vec3>& displacement) {
  for (int v : moved_) point_[2 * v + 1] = point_[2 * v] + displacement[v];
  // tet_volume_abs(p0, p1, p2, apex) term by term, the fixed bases' cross product taken from the
  // preparation; then summed in tetrahedron order, as swept_volume_abs_thesis sums.
  double* vol = vol_.data();
  for (size_t j = 0; j < nfixed_; ++j) {
    const FixedBase& f = fixed_[j];
    vol[f.slot] = std::abs(f.normal.dot(point_[f.apex] - f.p0)) / 6.0;
  }
  for (size_t j = 0; j < nmoving_; ++j) {
    const int32_t k = moving_[j];
    const Tet& t = tets_[k];
    vol[k] = tet_volume_abs(point_[t.corner[0]], point_[t.corner[1]], point_[t.corner[2]], point_[t.apex]);
  }
  double total = 0.0;
  for (size_t k = 0; k < tets_.size(); ++k) total += vol[k];
  return total;
}

double ThesisSweep::signed_volume(const std::vector<Vec3>& displacement) const {
  // The tetrahedron of apex i over corners q is (q1 - q0) x (q2 - q0) . d_i / 6 with q = p + u, u
  // the displacement of the corners already moved: (a0 + u1 - u0) x (b0 + u2 - u0) . d_i with a0,
  // b0 the original edges (triangle_swept_signed's stage term).
  auto moved_by = [&](int32_t c) -> Vec3 {
    return (c & 1) ? displacement[c >> 1] : Vec3(Vec3::Zero());
  };
  // A fixed base has u = 0: its term is its normal . d_i.
  double* vol = vol_.data();
  for (size_t j = 0; j < nfixed_; ++j) vol[fixed_[j].slot] = fixed_[j].normal.dot(displacement[fixed_[j].apex >> 1]);
  for (size_t j = 0; j < nmoving_; ++j) {
    const int32_t k = moving_[j];
    const Tet& t = tets_[k];
    const Vec3& p0 = point_[t.corner[0] & ~1];
    const Vec3& p1 = point_[t.corner[1] & ~1];
    const Vec3& p2 = point_[t.corner[2] & ~1];
    const Vec3 u0 = moved_by(t.corner[0]), u1 = moved_by(t.corner[1]), u2 = moved_by(t.corner[2]);
    const Vec3 a0 = p1 - p0, b0 = p2 - p0;
    vol[k] = cross(a0 + (u1 - u0), b0 + (u2 - u0)).dot(displacement[t.apex >> 1]);
  }
  double sweep = 0.0;
  for (size_t k = 0; k < tets_.size(); ++k) sweep += vol[k];
  return -sweep / 6.0;  // into the wall = against the outward normal = positive
}

double swept_volume_signed(const std::vector<Vec3>& vertices, const std::vector<Vec3i>& triangles,
                           const std::vector<Vec3>& displacement) {
  return swept_volume_signed(vertices, triangles, displacement, all_indices(triangles.size()));
}

double swept_volume_abs_thesis(const std::vector<Vec3>& vertices, const std::vector<Vec3i>& triangles,
                               const std::vector<Vec3>& displacement) {
  const VertexTriangles adj = build_vertex_triangles(static_cast<int>(vertices.size()), triangles);
  return swept_volume_abs_thesis(vertices, triangles, adj, displacement, all_indices(vertices.size()));
}

SweptCubic swept_volume_cubic(const std::vector<Vec3>& vertices, const std::vector<Vec3i>& triangles,
                              const std::vector<Vec3>& displacement) {
  return swept_volume_cubic(vertices, triangles, displacement, all_indices(triangles.size()));
}

}  // namespace tw
