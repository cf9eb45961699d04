#pragma once
// A triangle mesh that spheres touch: shared vertices, edge adjacency, a uniform-grid spatial index
// in the mesh's body frame, and local updates (triangles added or removed, vertices moved) that
// touch only the grid cells involved. Contact queries return one touch per contiguous patch.
//
// Arrays: vertices  #V x 3 (m, body frame); triangles #T x 3 vertex indices, counter-clockwise seen
// from the side particles are on (the outward normal is (b-a) x (c-a)).
//
// Contacts are two-sided (a sphere touches a triangle from either side; the normal points from the
// closest point to the sphere centre), so open sheets and closed surfaces both work.
//
// One contact per patch. The distance from the sphere centre to the surface has one local minimum
// per contiguous touching patch; those minima are the contacts. For each touched triangle the
// closest point lies on its face, one of its edges or one of its corners:
//  - a face point is always a minimum (a face contact covers its edges and corners);
//  - an edge point is a minimum only if every other triangle on that edge has its closest point
//    there too (otherwise a neighbouring face or edge is closer and covers it);
//  - a corner is a minimum only if every triangle around it has its closest point at the corner.
// Squared distance is convex on each triangle, so these rules find exactly the local minima.
// Minima that share a triangle (rounding at a shared edge or corner), and minima on triangles
// joined through touched triangles whose normals differ by less than patch_angle, are one patch:
// it keeps its deepest minimum. Hence one contact on a flat tessellated plane wherever the sphere
// is (no double force at shared edges, no jump when rolling across one), one contact along the
// edge normal on a convex edge, and one contact per face in a concave corner sharper than
// patch_angle (two in a 90 degree corner).
#include <cstdint>
#include <vector>

#include "triangle_grid.h"
#include "wall.h"

namespace tw {

struct TriangleMeshOptions {
  // Level-0 grid cell size (m); 0 chooses it from the triangle sizes (twice the median triangle
  // extent, enlarged if a few huge triangles would fill too many cells).
  double cell_size_m = 0.0;
  // Contacts on touched triangles joined by dihedral angles below this are one patch (rad). Two
  // penalty contacts on nearly parallel faces of a shallow concave crease would double the force
  // over a band of width ~ d tan(angle) around the crease; merging them avoids that.
  double patch_angle_rad = 5.0 * 3.14159265358979323846 / 180.0;
  // Shortcut for spheres over flat, axis-aligned, fully meshed cells (see touches_near): the same
  // contacts bit for bit, found without testing every triangle under the contact spot. Off only to
  // check that claim.
  bool flat_cells = true;
};

class TriangleMesh {
 public:
  // What a sphere's contact on this mesh costs against a plane's in the simulation's particle pass
  // (the query and the law), for the split of particles between threads: the walls built on a
  // mesh report it as their Wall::contact_cost. Fitted on bench peer's settled bed on its STL floor
  // so that one thread's cycles over the two shares match (docs/performance.md): 3 when contacts
  // are searched (the grid's masks), 1.75 when most triangles have a flat patch.
  static constexpr double kContactCost = 3.0, kPatchContactCost = 1.75;
  double contact_cost() const {
    return patches_ready_ && 2 * patch_count_ >= size_t(live_count_) ? kPatchContactCost : kContactCost;
  }

  TriangleMesh() = default;
  // Throws std::invalid_argument naming the first bad triangle or vertex.
  TriangleMesh(std::vector<Vec3> vertices, std::vector<Vec3i> triangles,
               const TriangleMeshOptions& options = TriangleMeshOptions());

  // --- local updates (the wearable walls call these) ---------------------------------------------
  int add_vertex(const Vec3& x);
  // Returns the new triangle's id. Ids of live triangles never change; freed ids may be reused.
  int add_triangle(const Vec3i& tri);
  void remove_triangle(int t);
  void move_vertex(int v, const Vec3& x);
  // Moves several vertices at once: each triangle around them is updated once. `around`, when
  // given, lists every live triangle incident to ids, each once, in any order, and possibly others
  // (a caller that keeps its own adjacency saves the look-up here).
  void move_vertices(const std::vector<int>& ids, const std::vector<Vec3>& positions,
                     const std::vector<int>* around = nullptr);
  // Rebuilds the whole spatial index (only for a deliberate change of cell size; never needed
  // after local updates). cell_size_m = 0 chooses it from the current triangles.
  void rebuild_index(double cell_size_m = 0.0);

  // --- queries -----------------------------------------------------------------------------------
  // Contact patches of a sphere (centre x, radius r, both in the body frame), one per contiguous
  // patch; feature = triangle id. Thread-safe. A sphere away from the mesh's box costs one inline
  // box test.
  void touches(const Vec3& x, double r, std::vector<WallTouch>& out) const { touches(x, r, -1, out); }
  // The same contacts, given the triangle this sphere touched at the last step (-1: none). Over a
  // flat part that triangle usually still holds the contact, and the grid confirms in O(1) that
  // nothing else can (TriangleGrid::flat_around); otherwise the search runs.
  void touches(const Vec3& x, double r, int64_t previous, std::vector<WallTouch>& out) const {
    if (!(r > 0.0 && grid_.reaches(x, r))) return;
    if (previous >= 0 && flat_cells_ && touch_again(x, r, previous, out)) return;
    touches_near(x, r, out);
  }
  // That shortcut alone: true when the triangle previous decided (appending its contact, or
  // nothing when out of reach), false when the search must run. Public for the tests.
  bool touch_again(const Vec3& x, double r, int64_t previous, std::vector<WallTouch>& out) const;
  // The first half of that shortcut: true when previous's flat patch decided it without the grid
  // (for the tests; touch_again runs it first).
  bool touch_on_patch(const Vec3& x, double r, int64_t previous, std::vector<WallTouch>& out) const;
  // Flat patches are built with the index and dropped at the first change of the surface (a worn
  // wall then uses the grid's masks alone). How many triangles have one (tests, benchmarks).
  size_t flat_patch_count() const;
  // t's flat patch box (false: none), for the tests.
  bool flat_patch_box(int t, Vec3& lo, Vec3& hi) const;

  // False only when no live triangle lies within `reach` of x (body frame): the test by which the
  // simulation keeps a wall off a particle's candidate list until the next neighbour-list rebuild.
  bool may_reach(const Vec3& x, double reach) const {
    return reach > 0.0 && grid_.reaches(x, reach) && grid_.any_within(x, reach);
  }
  // Radius of a ball about c (body frame) that holds every triangle (for motion bounds).
  double extent_about(const Vec3& c) const;
  // Running bounds on how the surface changed since construction: the sum over move_vertices calls
  // of the largest single vertex move (m), the number of those calls (each addition to the sum
  // rounds: a bound that must hold exactly allows half an ulp per call), and the number of
  // add_triangle calls.
  double vertex_travel_m() const { return vertex_travel_m_; }
  int64_t vertex_moves() const { return vertex_moves_; }
  int64_t triangles_added() const { return triangles_added_; }
  // Triangle updates of move_vertices that left the index alone (moves within the triangle's slack,
  // see TriangleGrid::move), for tests and benchmarks.
  int64_t moves_skipped() const { return moves_skipped_; }
  // Change windows, for a wall's candidate lists (core/wall_candidates.h). start_window() starts one
  // and returns its token, unique in the process. travel_since(token) bounds how far any point of a
  // live triangle has moved since: the longest path of one vertex (a point of a triangle moves by a
  // convex combination of its corners' moves), far tighter than vertex_travel_m's sum of each
  // call's largest move when successive calls move different vertices. added_since(token) counts
  // the triangles added. A token that is not the last one started gets infinity and added_since
  // -1: a later start ended its window. Outside a window moves pay nothing for it.
  uint64_t start_window();
  double travel_since(uint64_t token) const;
  int64_t added_since(uint64_t token) const;

  int vertex_count() const { return static_cast<int>(vertices_.size()); }
  int triangle_slots() const { return static_cast<int>(triangles_.size()); }
  int live_triangle_count() const { return live_count_; }
  bool alive(int t) const { return alive_[t] != 0; }
  const Vec3& vertex(int v) const { return vertices_[v]; }
  const Vec3i& triangle(int t) const { return triangles_[t]; }
  Vec3 normal(int t) const;  // unit outward normal
  // The corners of t in its own order, from the record a contact query has just read.
  const TriangleCorners& corners(int t) const { return rec_[t].g; }
  // Triangle t's vertex ids, as triangle(t), from the record that holds its corners.
  const int* corner_ids(int t) const { return rec_[t].v; }
  double area(int t) const;
  const std::vector<Vec3>& vertices() const { return vertices_; }
  // Live triangles only, compacted (for output).
  void live_triangles(std::vector<Vec3i>& tris, std::vector<int>& ids) const;
  // Live triangles around vertex v.
  const std::vector<int>& triangles_at(int v) const { return incident_[v]; }

  double patch_angle() const { return patch_angle_; }
  void set_patch_angle(double rad);
  const TriangleGrid& grid() const { return grid_; }

  void save_state(StateWriter& w) const;
  void load_state(StateReader& r);

 private:
  // Everything a contact query reads about one triangle, in two cache lines, and what a vertex
  // move needs to decide whether the index must hear of it.
  struct alignas(64) Record {
    TriangleCorners g;     // vertex positions (m)
    Vec3 n;                // unit normal (zero when degenerate)
    int v[3];              // vertex ids
    uint8_t degenerate;    // zero area: skipped by queries
    int8_t plane_axis;     // the axis along which all three corners share their coordinate, or -1
    double slack = 0.0;    // m: the index's slack for this triangle (TriangleGrid::slack)
    double travel = 0.0;   // m: corner travel since the index last registered it
  };
  static_assert(sizeof(Record) == 128, "a triangle record is two cache lines");

  enum class FlatFace { Touch, OutOfReach, Outside, Undecided };
  // A flat patch: an axis-plane triangle with the box around it inside which the surface is one
  // rectangle of its plane (TriangleGrid::cell_prism), and what its face test reads, in two cache
  // lines. A sphere resting on a floor touches the same triangle step after step; with the box
  // holding its ball, the triangle's face test alone decides its contact, without a cell look-up
  // (77 ns to 16-21 ns per query over the peer bed's floor, in cache).
  struct alignas(64) FlatPatch {
    double edge[3][3];        // per edge: unit in-plane normal into the triangle (along the plane's
                              // axes u, v) and offset: edge . (x_u, x_v, 1) = distance inside it
    Vec3 n;                   // the record's normal, bit for bit
    double plane = 0.0;       // the plane's coordinate
    float lo[3] = {1, 1, 1};  // the box, rounded inward; lo > hi: no patch
    float hi[3] = {0, 0, 0};
  };
  static_assert(sizeof(FlatPatch) == 128, "a flat patch is two cache lines");
  void build_flat_patches();
  void drop_flat_patches() {
    if (patches_ready_) patches_ = {}, patches_ready_ = false, patch_count_ = 0;
  }
  FlatFace patch_face(int t, const Vec3& x, double r, WallTouch& w) const;
  // patch_face on live triangle t, its contact appended: true when the patch decided.
  bool decided_on_patch(int t, const Vec3& x, double r, std::vector<WallTouch>& out) const;

  void touches_near(const Vec3& x, double r, std::vector<WallTouch>& out) const;
  // The flat path's face test of one triangle (touches_near's flat branch and touch_again).
  FlatFace flat_face(const Record& rec, int t, const Vec3& x, double r, WallTouch& w) const;

  void touches_general(const Vec3& x, double r, std::vector<WallTouch>& out) const;
  TriangleGrid::Geometry geometry() const;  // the records' corners, for the index's bookkeeping
  void check_triangle(const Vec3i& tri, const char* what) const;
  void update_geometry(int t);     // the record of t from its vertices
  // move_vertices' travel counters (vertex_travel_m, the change window) for the moves to come.
  void note_travel(const std::vector<int>& ids, const std::vector<Vec3>& positions);
  void set_geometry(Record& rec, const TriangleCorners& corners);  // the same, from its new corners
  void registered(int t);          // the index has just registered t: its slack, no travel
  void index_all(double cell_size_m);
  double choose_cell_size() const;

  std::vector<Vec3> vertices_;
  std::vector<Vec3i> triangles_;
  std::vector<uint8_t> alive_;
  int live_count_ = 0;
  std::vector<int> free_slots_;               // dead triangle ids, reused last-in first-out
  std::vector<Record, HugePageAllocator<Record>> rec_;  // per slot
  std::vector<std::vector<int>> incident_;    // per vertex: live triangles using it (for updates)
  // move_vertices' buffers, kept between calls (no meaning between them).
  std::vector<uint8_t> move_mark_;            // per slot, all zero between calls
  std::vector<int> move_touched_;
  std::vector<int> move_regrid_;
  std::vector<TriangleCorners> move_before_;
  TriangleGrid grid_;
  double patch_angle_ = TriangleMeshOptions().patch_angle_rad;
  double patch_cos_ = 0.0;
  bool flat_cells_ = true;
  std::vector<FlatPatch> patches_;            // per slot, while patches_ready_
  bool patches_ready_ = false;
  size_t patch_count_ = 0;                    // triangles with a patch, while patches_ready_
  double vertex_travel_m_ = 0.0;
  int64_t vertex_moves_ = 0;
  int64_t triangles_added_ = 0;
  int64_t moves_skipped_ = 0;
  // The change window (start_window): its token (0: none), its longest vertex path, the triangles
  // added before it, and per vertex the path in it (valid where window_stamp_ is the token).
  uint64_t window_ = 0;
  double window_travel_m_ = 0.0;
  int64_t window_added_from_ = 0;
  std::vector<double> window_path_;
  std::vector<uint64_t> window_stamp_;
};

}  // namespace tw
