#pragma once
// Swept volume of a displacement field over a triangle set: the volume between a triangle surface
// and the same surface with its vertices displaced, as three tetrahedra per triangle formed by
// moving the triangle's vertices one by one (thesis section 5.2.2, Fig. 5.1, Listing D.2).
//
// Arrays (all in the wall's body frame):
//   vertices      #V x 3  positions (m)
//   triangles     #T x 3  vertex indices, counter-clockwise seen from outside: the outward normal is
//                         (b - a) x (c - a), the same convention as core/triangle_mesh.h
//   displacement  #V x 3  per-vertex displacement (m); zero for vertices that do not move
//
// Vertices move in ascending index order, as the thesis's loop over its vertex array does. With
// signed volumes the total over a surface does not depend on that order except at open edges; with
// absolute volumes (the thesis's measure) it does.
//
// Sign: a swept volume is positive when the surface moves against its outward normal, i.e. into the
// wall, the direction in which wear removes material.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <vector>

#include "core/sort_unique.h"
#include "core/triangle_mesh.h"
#include "core/vec.h"

namespace tw {

// Vertex -> incident triangles, compressed rows: the triangles of vertex v are
// tri[offset[v]] .. tri[offset[v+1]-1], ascending.
struct VertexTriangles {
  std::vector<int> offset;  // #V + 1
  std::vector<int> tri;     // 3 #T
  const int* begin(int v) const { return tri.data() + offset[v]; }
  const int* end(int v) const { return tri.data() + offset[v + 1]; }
  int count(int v) const { return offset[v + 1] - offset[v]; }
};

// The squared length of the shortest edge at vertex v (its root is the shortest edge exactly: sqrt
// is monotone and correctly rounded).
inline double shortest_edge2(const std::vector<Vec3>& vertices, const std::vector<Vec3i>& triangles,
                             const VertexTriangles& adjacency, int v) {
  double edge2 = INFINITY;
  for (const int* t = adjacency.begin(v); t != adjacency.end(v); ++t) {
    const Vec3i& tri = triangles[*t];
    for (int k = 0; k < 3; ++k)
      if (tri[k] != v) edge2 = std::min(edge2, (vertices[tri[k]] - vertices[v]).squaredNorm());
  }
  return edge2;
}

// Throws std::invalid_argument when a triangle names a vertex outside [0, vertex_count).
VertexTriangles build_vertex_triangles(int vertex_count, const std::vector<Vec3i>& triangles);

// Triangles incident to any of `vertices`, each once, ascending. Cost O(k log k) in the number of
// incident triangles, independent of the mesh size.
void incident_triangles(const VertexTriangles& adjacency, const std::vector<int>& vertices,
                        std::vector<int>& out);
// The same list built with a mark per triangle (`mark`: room for every triangle, all clear on entry
// and on return) instead of sorting every incidence: only the ~3x fewer distinct triangles are
// sorted, and only when `ascending`. Cost O(k + u log u) for k incidences and u distinct triangles.
// Ascending, the result is identical to the function above (callers that sum over it keep that
// summation order); otherwise it is in the order the vertices' rows first name each triangle.
void incident_triangles(const VertexTriangles& adjacency, const std::vector<int>& vertices,
                        IdMarks& mark, std::vector<int>& out, bool ascending = true);


// Signed tetrahedron volume det(b - a, c - a, d - a) / 6: positive when d lies on the side that
// (b - a) x (c - a) points to. Inline: the thesis measure calls it for every tetrahedron of every
// evaluation (the build never contracts into FMA, so inlining changes no bit).
inline double tet_volume_signed(const Vec3& a, const Vec3& b, const Vec3& c, const Vec3& d) {
  return cross(b - a, c - a).dot(d - a) / 6.0;
}
// The thesis's getVolumeTetrahedron: |((b - a) x (c - a)) . (d - a)| / 6 (thesis section 5.2.2).
inline double tet_volume_abs(const Vec3& a, const Vec3& b, const Vec3& c, const Vec3& d) {
  return std::abs(cross(b - a, c - a).dot(d - a)) / 6.0;
}

// Swept volume of a displacement field scaled by s is a cubic in s when volumes are signed:
// V(s) = c1 s + c2 s^2 + c3 s^3 (each tetrahedron is s d . N(s) / 6 with the triangle normal N
// of degree 0, 1 or 2 in s depending on how many of its vertices moved before).
struct SweptCubic {
  double c1 = 0.0, c2 = 0.0, c3 = 0.0;   // m^3
  double operator()(double s) const { return s * (c1 + s * (c2 + s * c3)); }
  double derivative(double s) const { return c1 + s * (2.0 * c2 + 3.0 * s * c3); }
  // Sum of the magnitudes of the three terms at s: the scale against which rounding is judged.
  double magnitude(double s) const;
};

// Conditioning: the signed functions work with edges and displacements (the tetrahedron of a
// moving corner is (q1 - q0) x (q2 - q0) . d / 6), accurate to rounding relative to the swept volume
// however small the displacement. The thesis's measure is kept as written, from positions; its
// relative accuracy is only ~eps |x| / |d| (1e-16 * 1 m / 1e-12 m = 1e-4 for a 1e-12 m move of a
// mesh 1 m from the origin), which can exceed its own 1e-6 tolerance.
//
// --- one triangle ------------------------------------------------------------------------------
// p: the triangle's corners in its own (outward) order, d: their displacements, id: their global
// vertex indices (they move in ascending id order).
double triangle_swept_signed(const Vec3 p[3], const Vec3 d[3], const int id[3]);
SweptCubic triangle_swept_cubic(const Vec3 p[3], const Vec3 d[3], const int id[3]);

// --- a triangle set --------------------------------------------------------------------------
// Over the listed triangles only (pass the triangles incident to the moved vertices: the others
// contribute exactly nothing). `triangles_visited`, when given, is incremented per triangle.
double swept_volume_signed(const std::vector<Vec3>& vertices, const std::vector<Vec3i>& triangles,
                           const std::vector<Vec3>& displacement, const std::vector<int>& subset,
                           int64_t* triangles_visited = nullptr);
SweptCubic swept_volume_cubic(const std::vector<Vec3>& vertices, const std::vector<Vec3i>& triangles,
                              const std::vector<Vec3>& displacement, const std::vector<int>& subset,
                              int64_t* triangles_visited = nullptr);
// The same over a contact mesh whose records hold the triangles' current corners (the same
// positions, the same corner order: the same bits), read there in one block per triangle.
SweptCubic swept_volume_cubic(const TriangleMesh& mesh, const std::vector<Vec3>& displacement,
                              const std::vector<int>& subset, int64_t* triangles_visited = nullptr);

// The thesis's measure exactly as Listing D.2 computes it: for each moved vertex i in ascending
// order, for each triangle incident to i (ascending), the absolute volume of the tetrahedron formed
// by the triangle's current corners (vertices before i already moved) and i's new position; then i
// moves. `moved` must be ascending and contain every vertex with a non-zero displacement. The thesis
// loops over all vertices; the others' tetrahedra are flat (apex on a corner), so skipping them
// changes the sum only by their rounding noise (exactly nothing on an axis-aligned flat mesh).
double swept_volume_abs_thesis(const std::vector<Vec3>& vertices, const std::vector<Vec3i>& triangles,
                               const VertexTriangles& adjacency, const std::vector<Vec3>& displacement,
                               const std::vector<int>& moved, int64_t* triangles_visited = nullptr);

// The thesis's measure above for one moved set, laid out once for the several evaluations a
// solver makes on rescaled copies of one field. prepare() lists the tetrahedra in the thesis's
// order, each corner as an index into a table holding every vertex's position twice, original and
// displaced (a corner is displaced when its vertex is moved and comes before the apex); an
// evaluation fills in the displaced positions of the moved vertices and runs over the list without
// branches. abs_volume() is swept_volume_abs_thesis(..., moved) bit for bit: the same expressions
// on the same values in the same order. (The thesis's loop also displaces corners of unmoved
// vertices before the apex, by exactly zero: x + 0 equals x except that -0 becomes +0, and a zero's
// sign cannot change a non-zero volume nor survive the absolute value.) signed_volume() sums the
// same tetrahedra signed, in the well-conditioned edge form of triangle_swept_signed, vertex by
// vertex instead of triangle by triangle: it differs from swept_volume_signed over the incident
// triangles only by rounding, each sum carrying a relative error of at most ~n eps sum|tet| / |sum|
// for n tetrahedra, below 1e-12 for the few hundred tetrahedra of a wear update whose tetrahedra do
// not cancel (a field into the wall; the tests check 1e-12 on random fields). One preparation
// serves one solve at a time; the table costs 48 bytes per mesh vertex.
class ThesisSweep {
 public:
  // `moved` ascending, containing every vertex with a non-zero displacement in later evaluations.
  // connectivity_id (SweptMesh): when non-zero and equal to the last preparation's, with the same
  // moved set, the tetrahedra are those of last time and only the positions are read again (a wall
  // whose contacts persist moves the same vertices step after step).
  void prepare(const std::vector<Vec3>& vertices, const std::vector<Vec3i>& triangles,
               const VertexTriangles& adjacency, const std::vector<int>& moved, uint64_t connectivity_id = 0);
  double abs_volume(const std::vector<Vec3>& displacement);
  double signed_volume(const std::vector<Vec3>& displacement) const;
  // Tetrahedra per evaluation: the triangle incidences of the moved vertices.
  int64_t tetrahedra() const { return static_cast<int64_t>(tets_.size()); }

 private:
  // Corner k of a tetrahedron is point_[corner[k]]: point_[2 v] is vertex v's original position
  // (written by prepare() for every corner) and point_[2 v + 1] its displaced one (written by
  // abs_volume() for the moved vertices), so corner >> 1 is the vertex and the low bit says whether
  // the corner is displaced (for the apex, always).
  struct Tet {
    int32_t corner[3];
    int32_t apex;
  };
  // A tetrahedron whose three corners are all undisplaced (its apex is the lowest-numbered moved
  // vertex of its triangle, so no corner has moved before it) has the same base in every evaluation: its face normal (b - a) x (c - a) is
  // computed once per preparation, and an evaluation is one dot product with the apex. The same
  // values as the full expression, so abs_volume stays bit for bit the thesis measure; per-tetrahedron
  // volumes go to vol_ and are summed in the thesis's order.
  struct FixedBase {
    Vec3 normal;    // (p1 - p0) x (p2 - p0) of the undisplaced corners
    Vec3 p0;        // corner 0
    int32_t apex;   // into point_
    int32_t slot;   // index of the tetrahedron in tets_ (and vol_)
  };
  // f's corner 0 and normal from the current original positions of tetrahedron t's corners.
  void set_base(FixedBase& f, const Tet& t) const {
    f.p0 = point_[t.corner[0]];
    f.normal = cross(point_[t.corner[1]] - f.p0, point_[t.corner[2]] - f.p0);
  }
  uint64_t connectivity_id_ = 0;
  std::vector<int> moved_;
  std::vector<int> corners_;       // the vertices of the tetrahedra' corners, each once
  std::vector<uint8_t> mark_;      // per vertex, all zero outside prepare(): 1 moved, 2 in corners_
  std::vector<Vec3> point_;
  std::vector<Tet> tets_;
  std::vector<FixedBase> fixed_;   // [0, nfixed_): the tetrahedra with undisplaced bases, ascending slot
  std::vector<int32_t> moving_;    // [0, nmoving_): the others' slots, ascending
  size_t nfixed_ = 0, nmoving_ = 0;
  mutable std::vector<double> vol_;  // per tetrahedron, one evaluation's terms
};

// --- whole mesh conveniences (tests, studies) ---------------------------------------------------
double swept_volume_signed(const std::vector<Vec3>& vertices, const std::vector<Vec3i>& triangles,
                           const std::vector<Vec3>& displacement);
double swept_volume_abs_thesis(const std::vector<Vec3>& vertices, const std::vector<Vec3i>& triangles,
                               const std::vector<Vec3>& displacement);
SweptCubic swept_volume_cubic(const std::vector<Vec3>& vertices, const std::vector<Vec3i>& triangles,
                              const std::vector<Vec3>& displacement);

}  // namespace tw
