#pragma once
// Topology kernels of a tetrahedral mesh, as free functions on plain arrays (libigl style).
//
// Shapes and conventions used throughout:
//   nodes  #N      node coordinates (m)
//   tets   #M x 4  node indices; a tet (a,b,c,d) is positive when det[b-a, c-a, d-a] > 0
//   local face k of a tet is the face opposite its vertex k, with vertices kTetFace[k]; for a
//   positive tet (b-a) x (c-a) of that triangle points out of the tet (the same table as
//   python/tetwear/model/tet_kernels.py LOCAL_FACES, so faces agree between Python and C++)
//   face slot 4*t + k names local face k of tet t
#include <array>
#include <cstdint>
#include <vector>

#include "core/vec.h"

namespace tw {

using Tet = std::array<int, 4>;

inline constexpr int kTetFace[4][3] = {{1, 2, 3}, {0, 3, 2}, {0, 1, 3}, {0, 2, 1}};
// The six edges of a tet as local vertex pairs, and for each the two local faces that contain it
// (the faces opposite the two vertices not on the edge).
inline constexpr int kTetEdge[6][2] = {{0, 1}, {0, 2}, {0, 3}, {1, 2}, {1, 3}, {2, 3}};
inline constexpr int kEdgeFaces[6][2] = {{2, 3}, {1, 3}, {1, 2}, {0, 3}, {0, 2}, {0, 1}};

// det[b-a, c-a, d-a] / 6 (m^3).
inline double tet_signed_volume(const Vec3& a, const Vec3& b, const Vec3& c, const Vec3& d) {
  return (b - a).dot(cross(c - a, d - a)) / 6.0;
}
// #M signed volumes.
std::vector<double> tet_volumes(const std::vector<Vec3>& nodes, const std::vector<Tet>& tets);

// Outward-wound vertices of local face k of tet t.
inline Vec3i tet_face(const Tet& t, int k) {
  return Vec3i(t[kTetFace[k][0]], t[kTetFace[k][1]], t[kTetFace[k][2]]);
}
// Area vector of a triangle: 0.5 (b-a) x (c-a); its norm is the area, its direction the normal.
inline Vec3 triangle_area_vector(const Vec3& a, const Vec3& b, const Vec3& c) {
  return 0.5 * cross(b - a, c - a);
}

// Checks that every index lies in [0, n_nodes) and that no tet repeats a node; throws
// std::invalid_argument naming the first bad tet.
void check_tet_indices(const std::vector<Tet>& tets, int n_nodes);

// Face adjacency: #M x 4, entry k of tet t is the tet across local face k, or -1 on the boundary.
// Throws std::invalid_argument if a face is shared by more than two tets (non-conforming input).
std::vector<std::array<int, 4>> tet_face_adjacency(const std::vector<Tet>& tets, int n_nodes);

// Boundary faces (faces with no neighbour): outward-wound triangles #F x 3 (for positive tets),
// the owning tet and its local face index, in order of face slot.
struct BoundaryFaces {
  std::vector<Vec3i> faces;
  std::vector<int> owner;
  std::vector<int8_t> local_face;
};
BoundaryFaces tet_boundary_faces(const std::vector<Tet>& tets,
                                 const std::vector<std::array<int, 4>>& adjacency);

// Face-connected components of the tets with live[t] != 0 (live empty: all tets). comp gets a
// component id per tet (-1 for tets that are not live), numbered in order of their lowest tet;
// returns the number of components.
int tet_components(const std::vector<std::array<int, 4>>& adjacency, const std::vector<uint8_t>& live,
                   std::vector<int>& comp);

// Unique edges: edges #E x 2 (lower node first, sorted), and the six edge ids of every tet in the
// order of kTetEdge (#M x 6).
void tet_edges(const std::vector<Tet>& tets, int n_nodes, std::vector<std::array<int, 2>>& edges,
               std::vector<std::array<int, 6>>& tet_edge_ids);

// Compressed incidence lists: the items of key k are list[offsets[k] .. offsets[k+1]), ascending.
struct Incidence {
  std::vector<int> offsets;
  std::vector<int> list;
  int size(int k) const { return offsets[k + 1] - offsets[k]; }
  const int* begin(int k) const { return list.data() + offsets[k]; }
  const int* end(int k) const { return list.data() + offsets[k + 1]; }
};
// node -> tets that use it.
Incidence node_tet_incidence(const std::vector<Tet>& tets, int n_nodes);
// edge -> tets that contain it (from tet_edge_ids).
Incidence edge_tet_incidence(const std::vector<std::array<int, 6>>& tet_edge_ids, int n_edges);

}  // namespace tw
