#pragma once
// Small structured tet meshes for the tet-wall tests: boxes of cubes, each cube split into the six
// Kuhn (Freudenthal) tets along its 000-111 diagonal, which conform across neighbouring cubes.
#include <algorithm>
#include <array>
#include <vector>

#include "core/vec.h"
#include "tetwall/tet/tet_mesh.h"

namespace tw::test {

struct BoxMesh {
  std::vector<Vec3> nodes;
  std::vector<Tet> tets;
  int nx, ny, nz;
  double h;
  int node(int i, int j, int k) const { return i + (nx + 1) * (j + (ny + 1) * k); }
  // The six tets of cube (i, j, k) are 6 * cube(i, j, k) + 0..5.
  int cube(int i, int j, int k) const { return i + nx * (j + ny * k); }
  // Boundary faces (node triples) on the plane axis = value (value in cube units: 0 or n).
  std::vector<Vec3i> faces_on(int axis, int value) const {
    std::vector<Vec3i> out;
    for (const Tet& t : tets)
      for (int f = 0; f < 4; ++f) {
        const Vec3i tri = tet_face(t, f);
        bool on = true;
        for (int q = 0; q < 3; ++q) on = on && std::abs(nodes[tri[q]][axis] - value * h) < 1e-12 * h;
        if (on) out.push_back(tri);
      }
    return out;
  }
  // Boundary faces on the four side planes x = 0, x = nx, y = 0, y = ny: a plate held at its rim.
  std::vector<Vec3i> rim_faces() const {
    std::vector<Vec3i> rim;
    for (int axis = 0; axis < 2; ++axis)
      for (int v : {0, axis == 0 ? nx : ny}) {
        const auto f = faces_on(axis, v);
        rim.insert(rim.end(), f.begin(), f.end());
      }
    return rim;
  }
};

// nx x ny x nz cubes of edge h with the corner at `origin`. Tets of odd permutations come out
// negative on purpose (the wall must renumber them).
inline BoxMesh box_mesh(int nx, int ny, int nz, double h = 1.0, Vec3 origin = Vec3::Zero()) {
  BoxMesh m{{}, {}, nx, ny, nz, h};
  for (int k = 0; k <= nz; ++k)
    for (int j = 0; j <= ny; ++j)
      for (int i = 0; i <= nx; ++i) m.nodes.push_back(origin + h * Vec3(i, j, k));
  static const int perms[6][3] = {{0, 1, 2}, {0, 2, 1}, {1, 0, 2}, {1, 2, 0}, {2, 0, 1}, {2, 1, 0}};
  for (int k = 0; k < nz; ++k)
    for (int j = 0; j < ny; ++j)
      for (int i = 0; i < nx; ++i)
        for (const auto& p : perms) {
          int c[3] = {i, j, k};
          Tet t;
          t[0] = m.node(c[0], c[1], c[2]);
          for (int s = 0; s < 3; ++s) {
            ++c[p[s]];
            t[s + 1] = m.node(c[0], c[1], c[2]);
          }
          m.tets.push_back(t);
        }
  return m;
}

}  // namespace tw::test
