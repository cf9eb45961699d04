// Bindings of the triangle mesh (contact geometry with local updates) and the rigid mesh wall:
// built from numpy arrays (vertices (V,3) float64, triangles (T,3) integer), from STL files and from
// gmsh's node and triangle arrays.
#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/shared_ptr.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/tuple.h>
#include <nanobind/stl/vector.h>

#include <stdexcept>
#include <string>
#include <unordered_map>

#include "bind_util.h"
#include "core/mesh_wall.h"
#include "core/stl_io.h"
#include "core/triangle_mesh.h"

#include "bind_prelude.h"

namespace {

using twpy::Ints2;
using twpy::Points;

using Flat = nb::ndarray<const double, nb::ndim<1>, nb::c_contig, nb::device::cpu>;
using Tags = nb::ndarray<const uint64_t, nb::ndim<1>, nb::c_contig, nb::device::cpu>;

std::vector<Vec3> points(const Points& a, const char* what) { return twpy::points_from(a, what); }
std::vector<Vec3i> triangles(const Ints2& a, const char* what) { return twpy::index_rows_from<Vec3i, 3>(a, what); }

TriangleMeshOptions options(double cell_size_m, double patch_angle_rad) {
  TriangleMeshOptions o;
  o.cell_size_m = cell_size_m;
  o.patch_angle_rad = patch_angle_rad;
  return o;
}

// gmsh's arrays (gmsh.model.mesh.getNodes() and getElementsByType(2)): node tags (N,), their
// coordinates flattened (3N,), triangle node tags flattened (3T,). Tags are 1-based and need not be
// contiguous.
std::pair<std::vector<Vec3>, std::vector<Vec3i>> from_gmsh_arrays(const Tags& node_tags, const Flat& coords,
                                                                   const Tags& tri_nodes) {
  const size_t n = node_tags.shape(0);
  if (coords.shape(0) != 3 * n)
    throw std::invalid_argument("gmsh surface: " + std::to_string(n) + " node tags but " +
                                std::to_string(coords.shape(0)) + " coordinates (expected 3 per node)");
  if (tri_nodes.shape(0) % 3 != 0)
    throw std::invalid_argument("gmsh surface: triangle node tags hold " + std::to_string(tri_nodes.shape(0)) +
                                " entries, expected 3 per triangle (element type 2, 3-node triangles)");
  std::unordered_map<uint64_t, int> index;
  index.reserve(n);
  std::vector<Vec3> v(n);
  for (size_t i = 0; i < n; ++i) {
    v[i] = Vec3(coords(3 * i), coords(3 * i + 1), coords(3 * i + 2));
    if (!index.emplace(node_tags(i), static_cast<int>(i)).second)
      throw std::invalid_argument("gmsh surface: node tag " + std::to_string(node_tags(i)) + " appears twice");
  }
  std::vector<Vec3i> t(tri_nodes.shape(0) / 3);
  for (size_t i = 0; i < t.size(); ++i)
    for (int k = 0; k < 3; ++k) {
      auto it = index.find(tri_nodes(3 * i + k));
      if (it == index.end())
        throw std::invalid_argument("gmsh surface: triangle " + std::to_string(i) + " uses node tag " +
                                    std::to_string(tri_nodes(3 * i + k)) + ", which is not among the node tags");
      t[i][k] = it->second;
    }
  return {std::move(v), std::move(t)};
}

nb::list touches_list(const std::vector<WallTouch>& t) {
  nb::list out;
  for (const WallTouch& w : t)
    out.append(twpy::make_dict({{"point", nb::cast(arr(w.point))},
                                {"normal", nb::cast(arr(w.normal))},
                                {"overlap", nb::cast(w.overlap)},
                                {"feature", nb::cast(w.feature)}}));
  return out;
}

nb::dict stl_dict(const StlSurface& s) {
  return twpy::make_dict({{"vertices", nb::cast(twpy::copy3(s.vertices))},
                          {"triangles", nb::cast(twpy::copy_tris(s.triangles))},
                          {"binary", nb::cast(s.binary)},
                          {"facets_read", nb::cast(s.facets_read)},
                          {"degenerate_dropped", nb::cast(s.degenerate_dropped)},
                          {"duplicates_dropped", nb::cast(s.duplicates_dropped)},
                          {"flipped", nb::cast(s.flipped)}});
}

StlSurface load_stl(const std::string& path, double scale, double tol) {
  StlOptions o;
  o.scale = scale;
  o.merge_tolerance_m = tol;
  return read_stl(path, o);
}

constexpr double kDefaultPatchAngle = TriangleMeshOptions().patch_angle_rad;

}  // namespace

void bind_mesh(nb::module_& m) {
  m.def("read_stl", [](const std::string& path, double scale, double merge_tolerance_m) {
        return stl_dict(load_stl(path, scale, merge_tolerance_m));
      }, "path"_a, "scale"_a = 1.0, "merge_tolerance_m"_a = -1.0,
      "Reads an ASCII or binary STL file into shared vertices and triangles (duplicate corners merged "
      "within merge_tolerance_m, default 1e-7 x bounding-box diagonal; windings turned to the stored "
      "normals). Returns a dict with vertices, triangles and repair counts.");

  nb::class_<TriangleMesh>(m, "TriangleMesh",
                           "Triangle mesh contact geometry with a grid index and local updates (body frame).")
      .def("__init__", [](TriangleMesh* self, const Points& v, const Ints2& t, double cell, double angle) {
             new (self) TriangleMesh(points(v, "vertices"), triangles(t, "triangles"), options(cell, angle));
           }, "vertices"_a, "triangles"_a, "cell_size_m"_a = 0.0, "patch_angle_rad"_a = kDefaultPatchAngle)
      .def_static("from_stl", [](const std::string& path, double scale, double tol, double cell, double angle) {
                    StlSurface s = load_stl(path, scale, tol);
                    return TriangleMesh(std::move(s.vertices), std::move(s.triangles), options(cell, angle));
                  }, "path"_a, "scale"_a = 1.0, "merge_tolerance_m"_a = -1.0, "cell_size_m"_a = 0.0,
                  "patch_angle_rad"_a = kDefaultPatchAngle)
      .def_static("from_gmsh", [](const Tags& tags, const Flat& coords, const Tags& tri, double cell, double angle) {
                    auto [v, t] = from_gmsh_arrays(tags, coords, tri);
                    return TriangleMesh(std::move(v), std::move(t), options(cell, angle));
                  }, "node_tags"_a, "node_coords"_a, "triangle_node_tags"_a, "cell_size_m"_a = 0.0,
                  "patch_angle_rad"_a = kDefaultPatchAngle,
                  "From gmsh.model.mesh.getNodes() (tags, flat coordinates) and the node tags of "
                  "getElementsByType(2) (3-node triangles).")
      .def("touches", [](const TriangleMesh& mesh, Arr3 x, double r) {
             std::vector<WallTouch> t;
             mesh.touches(vec(x), r, t);
             return touches_list(t);
           }, "x"_a, "r"_a, "contact patches of a sphere (body frame): list of dicts point, normal, overlap, feature")
      .def("add_vertex", [](TriangleMesh& mesh, Arr3 x) { return mesh.add_vertex(vec(x)); }, "x"_a)
      .def("add_triangle", [](TriangleMesh& mesh, int a, int b, int c) { return mesh.add_triangle(Vec3i(a, b, c)); },
           "a"_a, "b"_a, "c"_a)
      .def("remove_triangle", &TriangleMesh::remove_triangle, "t"_a)
      .def("move_vertex", [](TriangleMesh& mesh, int v, Arr3 x) { mesh.move_vertex(v, vec(x)); }, "v"_a, "x"_a)
      .def("move_vertices", [](TriangleMesh& mesh, const std::vector<int>& ids, const Points& x) {
             mesh.move_vertices(ids, points(x, "positions"));
           }, "ids"_a, "positions"_a)
      .def("rebuild_index", &TriangleMesh::rebuild_index, "cell_size_m"_a = 0.0)
      .def_prop_ro("vertex_count", &TriangleMesh::vertex_count)
      .def_prop_ro("triangle_slots", &TriangleMesh::triangle_slots)
      .def_prop_ro("live_triangle_count", &TriangleMesh::live_triangle_count)
      .def("alive", [](const TriangleMesh& mesh, int t) {
             if (t < 0 || t >= mesh.triangle_slots()) throw nb::index_error("no such triangle slot");
             return mesh.alive(t);
           }, "t"_a)
      .def("normal", [](const TriangleMesh& mesh, int t) { return arr(mesh.normal(t)); }, "t"_a)
      .def("area", &TriangleMesh::area, "t"_a)
      .def_prop_ro("vertices", [](const TriangleMesh& mesh) { return twpy::copy3(mesh.vertices()); },
                   nb::rv_policy::move, "copy of the vertices (V,3), body frame")
      .def("live_triangles", [](const TriangleMesh& mesh) {
             std::vector<Vec3i> t;
             std::vector<int> ids;
             mesh.live_triangles(t, ids);
             return nb::make_tuple(twpy::copy_tris(t), twpy::copy1(ids));
           }, "(triangles (T,3), ids (T,)) of the live triangles")
      .def_prop_ro("patch_angle_rad", &TriangleMesh::patch_angle)
      .def_prop_ro("cell_size_m", [](const TriangleMesh& mesh) { return mesh.grid().cell_size(); })
      .def("index_stats", [](const TriangleMesh& mesh) {
        nb::list cells;
        for (int l = 0; l < mesh.grid().levels(); ++l) cells.append(mesh.grid().cell_count(l));
        return twpy::make_dict({{"cell_size_m", nb::cast(mesh.grid().cell_size())},
                                {"levels", nb::cast(mesh.grid().levels())},
                                {"cells_per_level", cells},
                                {"entries", nb::cast(mesh.grid().entry_count())}});
      });

  nb::class_<MeshWall, Wall>(m, "MeshWall",
                             "A rigid triangle-mesh wall: the mesh in the wall's body frame, moved by its motion; "
                             "per-triangle fields contact_count, normal_force_sum_n, normal_impulse_n_s.")
      .def("__init__", [](MeshWall* self, const Points& v, const Ints2& t, double cell, double angle) {
             new (self) MeshWall(points(v, "vertices"), triangles(t, "triangles"), options(cell, angle));
           }, "vertices"_a, "triangles"_a, "cell_size_m"_a = 0.0, "patch_angle_rad"_a = kDefaultPatchAngle)
      .def_static("from_stl", [](const std::string& path, double scale, double tol, double cell, double angle) {
                    StlSurface s = load_stl(path, scale, tol);
                    return std::make_shared<MeshWall>(std::move(s.vertices), std::move(s.triangles), options(cell, angle));
                  }, "path"_a, "scale"_a = 1.0, "merge_tolerance_m"_a = -1.0, "cell_size_m"_a = 0.0,
                  "patch_angle_rad"_a = kDefaultPatchAngle)
      .def_static("from_gmsh", [](const Tags& tags, const Flat& coords, const Tags& tri, double cell, double angle) {
                    auto [v, t] = from_gmsh_arrays(tags, coords, tri);
                    return std::make_shared<MeshWall>(std::move(v), std::move(t), options(cell, angle));
                  }, "node_tags"_a, "node_coords"_a, "triangle_node_tags"_a, "cell_size_m"_a = 0.0,
                  "patch_angle_rad"_a = kDefaultPatchAngle)
      .def_prop_ro("mesh", [](MeshWall& w) -> TriangleMesh& { return w.mesh(); }, nb::rv_policy::reference_internal,
                   "the wall's TriangleMesh (body frame)")
      .def("reset_fields", &MeshWall::reset_fields);
}
