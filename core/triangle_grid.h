#pragma once
// The spatial index of a triangle mesh: a hierarchy of uniform grids in the mesh's body frame.
// Level 0 has cells of size h (about two triangle sizes) that list the triangles overlapping them
// (exact triangle-box test), each with its bounding box inside the cell (16 bytes per entry, kept
// in the cell); level l > 0 has cells of size h 2^l that exist only where a level-0 cell below
// them does. Every cell keeps the bounding box of what it contains.
//
// A query for a ball (x, r) clips the ball against the content boxes top-down and looks up only the
// level-0 cells that the clipped ball reaches, then only the triangles whose boxes it reaches: a
// ball far from the mesh costs one box test (outside the mesh's box) or a few look-ups at the level
// whose cells are as large as the ball; a ball touching a surface reaches the few cells under its
// contact spot and the few triangles there, however many triangles the mesh has and however large
// the ball is relative to them.
//
// Storage: cells are hashed by their coordinates, so the mesh may grow or move anywhere within 2^18
// cells of the origin. When the level-0 cells fill at least half of their bounding box (flat and
// gently curved walls), that box is stored as an array instead (densify()): a cell's place follows
// from its coordinates, one dependent memory access less. Queries issue the memory accesses of all
// cells, then of all triangles, before using them (they overlap instead of chaining), and large
// arrays sit on huge pages: on a dense mesh the cost of a contact is memory latency, not arithmetic.
//
// Updates are local: inserting or erasing a triangle touches its own level-0 cells and their
// ancestors, never the rest of the index.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <string>
#include <unordered_map>
#include <utility>
#include <vector>

#include "huge_page_allocator.h"
#include "triangle_geometry.h"
#include "vec.h"

namespace tw {

struct TriangleCorners {
  Vec3 a, b, c;
};

class TriangleGrid {
 public:
  // Empties the index. cell_size_m: level-0 cell size h; levels: number of levels (>= 1).
  void reset(double cell_size_m, const Vec3& origin, int levels);
  bool empty() const { return live_nodes_ == 0; }
  double cell_size() const { return h_; }
  int levels() const { return levels_; }
  const Vec3& origin() const { return origin_; }

  // The corners of the triangles in the index, for the bookkeeping of flat cells (below).
  struct Geometry {
    const void* ctx;
    const TriangleCorners& (*corners)(const void* ctx, int t);
    const TriangleCorners& operator()(int t) const { return corners(ctx, t); }
  };
  // Registers triangle t (its corners g) in the level-0 cells it overlaps. Throws
  // std::length_error if it lies too far from the origin for the cell keys.
  void insert(int t, const TriangleCorners& g, Geometry geom);
  // Removes t; g must be the geometry it was inserted with (geom: the others' current corners).
  void erase(int t, const TriangleCorners& g, Geometry geom);
  // Gives t, registered with corners `before`, the corners `after` (geom: every triangle's current
  // corners, t's being `after`). Wear moves vertices by nanometres every step, so the common case
  // must cost next to nothing. A triangle in no axis-aligned plane is registered with a slack of
  // kMoveSlack cells (slack(t)): it is listed in every cell within that distance of it, and its
  // entries hold its box grown by it. While its corners have travelled (summed over moves, largest
  // coordinate) less than the slack since it was registered, every point of it lies within the
  // slack of where it was, so it is still listed wherever it overlaps and its entries still hold
  // it: the caller skips move() (may_skip_move says when, from the travel it keeps per triangle,
  // next to the rest of what it reads for that triangle). Beyond the slack, move() registers t
  // again:
  //  - the same cells: in place (new entry boxes; the content boxes of its cells, their ancestors
  //    and the mesh grow where they no longer hold it; boxes never shrink here: a box larger than
  //    its content only lets queries visit a few more triangles, which the exact tests reject;
  //    erase() recomputes them exactly);
  //  - other cells: t is erased and inserted.
  // Triangles in an axis plane (floors and box walls: they make flat cells) have no slack and must
  // be moved at every change, so flat flags stay exact. Returns false when t was re-inserted.
  bool move(int t, const TriangleCorners& before, const TriangleCorners& after, Geometry geom);
  // The slack t was last registered with (m): 0 for triangles in an axis plane or over more than
  // kMoveCells cells, which must be moved at every change.
  double slack(int t) const { return placement_[t].slack; }
  // May t, registered with `slack`, move its corners to `after` by `step` (corner_step) without
  // move()? `travel`: the summed steps skipped since t was registered (0 after insert() and move());
  // increased by this one when the answer is yes.
  static bool may_skip_move(double slack, double& travel, double step, const TriangleCorners& after) {
    if (!(slack > 0.0) || in_axis_plane(after)) return false;
    if (!(travel + step < slack)) return false;
    travel += step;
    return true;
  }
  // The largest corner-coordinate move from `before` to `after`: zero exactly when the corners are
  // unchanged (the coordinates are finite).
  static double corner_step(const TriangleCorners& before, const TriangleCorners& after) {
    return std::max({(after.a - before.a).cwiseAbs().maxCoeff(), (after.b - before.b).cwiseAbs().maxCoeff(),
                     (after.c - before.c).cwiseAbs().maxCoeff()});
  }
  // Do all three corners share one coordinate along some axis? (Only such triangles make flat cells.)
  static bool in_axis_plane(const TriangleCorners& g) {
    for (int a = 0; a < 3; ++a)
      if (g.a[a] == g.b[a] && g.b[a] == g.c[a]) return true;
    return false;
  }
  // The one axis along which all three corners share their coordinate, or -1 (none, or two: a
  // triangle of zero area).
  static int plane_axis_of(const TriangleCorners& g) {
    int axis = -1;
    for (int a = 0; a < 3; ++a)
      if (g.a[a] == g.b[a] && g.b[a] == g.c[a]) {
        if (axis >= 0) return -1;
        axis = a;
      }
    return axis;
  }
  // Starts loading what move(t, ...) reads first (callers moving many triangles prefetch ahead).
  void prefetch_placement(int t) const {
    if (static_cast<size_t>(t) < placement_.size()) {
      __builtin_prefetch(&placement_[t]);
      __builtin_prefetch(reinterpret_cast<const char*>(&placement_[t]) + sizeof(Placement) - 1);
    }
  }
  // Between begin_bulk() and end_bulk(), insertions skip the per-cell flat bookkeeping; end_bulk
  // does it once for every cell.
  void begin_bulk() { bulk_ = true; }
  void end_bulk(Geometry geom);
  // After a bulk insertion: if the level-0 cells fill at least half of their bounding box, store
  // that box's cells as an array (a cell's place is computed from its coordinates: one dependent
  // memory access less per cell than a hashed key). Cells added outside the box are hashed.
  void densify();
  bool dense() const { return dn_[0] > 0; }

  // Can a ball (x, r) reach anything at all? One box test against the mesh's (conservative) box.
  bool reaches(const Vec3& x, double r) const {
    const double reach = r + pad_ + 1e-9 * r;
    return live_nodes_ != 0 && box_distance2(x, root_lo_, root_hi_) <= reach * reach;
  }

  // A conservative box around every triangle in the index (it only grows), body frame.
  void bounds(Vec3& lo, Vec3& hi) const {
    lo = root_lo_ - Vec3::Constant(pad_);
    hi = root_hi_ + Vec3::Constant(pad_);
  }

  // Calls visit(t) once for every triangle t whose box, in a level-0 cell the ball (x, r) may
  // reach, the ball may reach: a superset of the triangles within distance r of x. Before the
  // visits of a batch of cells, prefetch(t) is called for each of its triangles, so that the
  // caller's loads of per-triangle data overlap. Thread-safe against other queries.
  template <class Prefetch, class Visit>
  void query(const Vec3& x, double r, Prefetch&& prefetch, Visit&& visit) const;
  template <class Visit>
  void query(const Vec3& x, double r, Visit&& visit) const {
    query(x, r, [](int) {}, visit);
  }
  // True when query(x, r) would visit any triangle; stops at the first.
  bool any_within(const Vec3& x, double r) const;

  // Flat cells: a level-0 cell whose triangles all lie exactly in one axis-aligned plane (every
  // vertex has the same coordinate along that axis) and cover the cell's section of that plane
  // completely (clipped areas sum to h^2). Floors and box walls are made of them.
  //
  // query_flat: if the ball reaches only flat cells of one plane, the surface inside the ball is a
  // disk of that plane; the triangles whose boxes contain the ball centre's projection onto it are
  // returned in ids (at most max_ids; prefetch(t) is called for each), with the plane.
  enum class FlatQuery { Nothing, Plane, General };
  template <class Prefetch>
  FlatQuery query_flat(const Vec3& x, double r, int* ids, int& nids, int max_ids, int& axis, double& coord,
                       Prefetch&& prefetch) const;
  size_t flat_cell_count() const;
  // flat_around: true when the surface inside the ball (x, r), with the slack of query_flat, is a
  // convex part of the plane through p normal to axis (coordinate p[axis]): take the finest level whose
  // 3 x 3 x 3 block around the cell holding p holds the ball's box. At level 0, the cells the box
  // reaches in p's layer are absent or planar in this plane with pairwise compatible covers, and
  // those in other layers absent (planar_around); above, that cell is flat in this plane and every
  // cell of its block that the box reaches is absent or flat in the same plane (then every level-0
  // cell the ball reaches is absent or flat in it). O(1): one cell is read.
  bool flat_around(const Vec3& p, int axis, const Vec3& x, double r) const {
    if (live_nodes_ == 0) return false;
    const double plane = p[axis];
    // Twice query_flat's slack: its clipped ball box (whose half-width is a rounded root of the
    // squared reach) lies inside this one.
    const double reach = r + 2.0 * (pad_ + 1e-9 * r);
    int64_t c0[3], lo0[3], hi0[3];  // level-0 coordinates: p's cell, the ball box's corners
    for (int a = 0; a < 3; ++a) {
      c0[a] = coord_of(p, a);
      lo0[a] = coord(x[a] - reach, a);
      hi0[a] = coord(x[a] + reach, a);
    }
    int level = 0;  // cells of at least the reach: one neighbour each way may suffice
    while (level + 1 < levels_ && h_ * double(int64_t(1) << level) < reach) ++level;
    for (; level < levels_; ++level) {
      int64_t c[3], lo[3], hi[3];
      bool inside = true;
      for (int a = 0; a < 3; ++a) {  // >> floors: the ancestors' coordinates, as insert() forms them
        c[a] = c0[a] >> level;
        lo[a] = (lo0[a] >> level) - c[a];
        hi[a] = (hi0[a] >> level) - c[a];
        inside = inside && lo[a] >= -1 && hi[a] <= 1;
      }
      if (!inside) continue;
      const int n = find_cell(level, c[0], c[1], c[2]);
      if (n < 0) return false;
      const Node& node = nodes_[n];
      if (level == 0) return planar_around(node, axis, plane, lo, hi);
      if (node.flat_axis != axis || node.plane_coord != plane) return false;
      for (int64_t i = lo[0]; i <= hi[0]; ++i)
        for (int64_t j = lo[1]; j <= hi[1]; ++j)
          for (int64_t k = lo[2]; k <= hi[2]; ++k)
            if (!(node.flat_hood >> hood_bit(i, j, k) & 1u)) return false;
      return true;
    }
    return false;
  }
  // cell_prism: a box P around the level-0 cell holding p (on the plane through p normal to axis)
  // such that every triangle listed in a level-0 cell P reaches lies in that plane and together
  // they cover P's section of it: the surface inside P is one rectangle of the plane. A ball whose
  // box (with twice query_flat's slack, as flat_around) lies in P meets the surface only in a convex
  // piece of that rectangle, which flat_around would also have found, without reading a cell. The
  // cell must be planar in that plane; P starts as its cover grown by kPrismCells cells in the
  // plane and twice that across it (spheres of a few cells, as on a fine mesh, fit), and shrinks
  // away from the cells that hold other surface or leave a gap, never into the cover. False when
  // there is none. For building TriangleMesh's flat patches: `cache` keeps each cell's answer and
  // each column's nearest surface above and below, so a floor's cells cost O(cells) together.
  static constexpr int kPrismCells = 4;
  struct PrismCache {
    struct Prism { bool ok; Vec3 lo, hi; };
    std::unordered_map<uint64_t, Prism> cells;
    std::unordered_map<uint64_t, std::pair<int, int>> columns;  // layers to the nearest surface above, below
  };
  bool cell_prism(int axis, const Vec3& p, Vec3& lo, Vec3& hi, PrismCache& cache) const;
  double pad() const { return pad_; }
  // The bit of the cell at offset (i, j, k), each in -1 .. 1, in a flat_hood or plane_hood mask.
  static int hood_bit(int64_t i, int64_t j, int64_t k) { return int((i + 1) * 9 + (j + 1) * 3 + (k + 1)); }
  // The bit of a pair q < q' of the 3 x 3 cells of a layer (q = 3 (du + 1) + (dv + 1)) in plane_pairs.
  static int pair_bit(int q, int q2) { return q * (17 - q) / 2 + (q2 - q - 1); }

  // Statistics (tests, benchmarks).
  size_t cell_count(int level) const;
  size_t entry_count() const;  // triangle registrations in level-0 cells
  // move() calls that registered a triangle again in place, that re-inserted it.
  size_t moves_in_place() const { return moves_in_place_; }
  size_t moves_rebinned() const { return moves_rebinned_; }
  // Checks the whole index against the corners of the live triangles (live[t] != 0; geom: their
  // corners): each is listed exactly in the cells its placement record names, which are what
  // insert() would choose for it when it has no slack, and otherwise include every cell it overlaps
  // and none farther than twice its slack (its travel since registration is below the slack); its
  // record's box holds it and is at most twice its slack larger; its entries store that box (clipped
  // and quantised as insert() does); content boxes hold their entries, and
  // ancestors and the mesh box their descendants' entries (to 1e-9 cell sizes, far inside the
  // queries' slack); every flat flag is what recompute_flat() gives. Returns "" or the first
  // inconsistency. O(index); for tests.
  std::string audit(Geometry geom, const std::vector<uint8_t>& live) const;

 private:
  // A triangle in a level-0 cell with its bounding box (clipped to the cell), as 16-bit fractions
  // of the inflated cell, rounded outward.
  struct Entry {
    int32_t tri;
    uint16_t lo[3], hi[3];
  };
  // A cell. Level-0 cells keep their first kInline entries in place (one contiguous block with the
  // box and count: one memory access for a typical cell), the rest in `more`.
  static constexpr int kInline = 19;
  struct alignas(64) Node {
    float lo[3], hi[3];          // content box: fractions of the inflated cell, rounded outward
    int32_t count = 0;           // level 0: entries; level > 0: child cells present
    int32_t level = -1;          // -1: free slot
    // Flat cells. Level 0: every triangle listed lies in one axis plane and they cover the cell's
    // square in it exactly once (see query_flat). Level l > 0: every child is absent or flat in one
    // plane, and the flat children cover the cell's square (the surface inside is that square).
    double plane_coord = 0.0;    // flat or planar cells: the coordinate of their plane along its
                                 // axis (flat_axis; at level 0 plane_axis, which a flat cell shares)
    int32_t flat_axis = -1;      // axis of a flat cell, else -1
    uint32_t flat_hood = 0;      // level > 0, flat cells: bit hood_bit(d) set for each cell d of the
                                 // same level in its 3 x 3 x 3 block that is absent or flat in the
                                 // same plane
    // Planar cells (level 0): every triangle listed lies in one axis plane and they cover exactly
    // once a rectangle of the cell's square (all of it for a flat cell; a floor's rim cell holds
    // the part inside the rim). See plane_masks.
    int32_t plane_axis = -1;     // axis of a planar cell, else -1
    uint32_t plane_hood = 0;     // bit hood_bit(d): the cell d of the 3 x 3 x 3 block is absent, or
                                 // (in this cell's layer of the plane) planar in the same plane
    uint64_t plane_pairs = 0;    // bit pair_bit(q, q') for two cells of the layer's 3 x 3: the
                                 // covers are compatible (each lies in the other's clip)
    double cover[4] = {0, 0, 0, 0};  // the covered rectangle: u_lo, u_hi, v_lo, v_hi, with u and v
                                     // the axes after plane_axis in cyclic order
    Entry inl[kInline];          // level 0: entries 0 .. kInline-1
    std::vector<Entry> more;     // level 0: entries kInline ..
    const Entry& entry(int k) const { return k < kInline ? inl[k] : more[k - kInline]; }
    Entry& entry(int k) { return k < kInline ? inl[k] : more[k - kInline]; }
    void push(const Entry& e) {
      if (count < kInline) inl[count] = e;
      else more.push_back(e);
      ++count;
    }
    void remove_at(int k) {  // order is irrelevant: the last entry takes its place
      entry(k) = entry(count - 1);
      if (count > kInline) more.pop_back();
      --count;
    }
  };
  // A planar cell of this plane (its triangles all in it, covering one rectangle of its square).
  static bool planar_in(const Node& node, int axis, double plane) {
    return node.plane_axis == axis && node.plane_coord == plane;
  }
  // flat_around at level 0: node is p's cell, lo .. hi the reached offsets (each in -1 .. 1).
  // Covers that are pairwise compatible are the cells' parts of one convex set Q (the intersection
  // of their clips), and no absent cell of the layer meets Q (a cover reaching a side would have
  // registered its triangle in the cell beyond it): the surface inside the box is the box's part of
  // Q, convex, and so is its part inside the ball.
  static bool planar_around(const Node& node, int axis, double plane, const int64_t lo[3], const int64_t hi[3]) {
    if (!planar_in(node, axis, plane)) return false;
    int layer[9], nl = 0;  // the reached cells of p's layer, as 3 (du + 1) + (dv + 1)
    const int u = (axis + 1) % 3, v = (axis + 2) % 3;
    for (int64_t i = lo[0]; i <= hi[0]; ++i)
      for (int64_t j = lo[1]; j <= hi[1]; ++j)
        for (int64_t k = lo[2]; k <= hi[2]; ++k) {
          if (!(node.plane_hood >> hood_bit(i, j, k) & 1u)) return false;
          const int64_t d[3] = {i, j, k};
          if (d[axis] == 0) layer[nl++] = int(3 * (d[u] + 1) + (d[v] + 1));
        }
    for (int a = 0; a < nl; ++a)
      for (int b = a + 1; b < nl; ++b)
        if (!(node.plane_pairs >> pair_bit(std::min(layer[a], layer[b]), std::max(layer[a], layer[b])) & 1u))
          return false;
    return true;
  }
  struct Slot {
    uint64_t key;
    int32_t node;
  };
  struct Range {
    int64_t lo[3], hi[3];
    int64_t count() const { return (hi[0] - lo[0] + 1) * (hi[1] - lo[1] + 1) * (hi[2] - lo[2] + 1); }
  };
  static constexpr uint64_t kEmpty = ~uint64_t(0);
  static constexpr int kBits = 19;                      // per coordinate in a key
  static constexpr int64_t kOffset = int64_t(1) << (kBits - 1);
  static constexpr int64_t kDirect = 16;                // look up level-0 cells directly up to this many
  static constexpr double kQuant = 65535.0;
  // move(): triangles over more level-0 cells than this are always re-inserted (and have no
  // slack); the others, unless in an axis plane, are registered with this slack, as a fraction of
  // a cell (0.5 um for 8 mm cells: far beyond a realistic wear rate's thousands of steps, and four
  // entry quanta). Queries meet it: a sphere resting on a worn face (no longer in an axis plane)
  // reaches the entry boxes within sqrt(2 r slack) of its contact, 0.16 mm for r = 25 mm (with
  // 1/1024, 0.6 mm: a neighbouring triangle's record loaded and tested in about a third of the
  // contacts of the vibrating screen). Larger moves re-register the triangle, as without slack.
  static constexpr int kMoveCells = 64;
  static constexpr double kMoveSlack = 1.0 / 16384.0;

  static uint64_t key(int level, int64_t i, int64_t j, int64_t k) {
    return (uint64_t(level) << (3 * kBits)) | (uint64_t(i + kOffset) << (2 * kBits)) |
           (uint64_t(j + kOffset) << kBits) | uint64_t(k + kOffset);
  }
  static uint64_t mix(uint64_t z) {  // splitmix64 finaliser (Steele et al. 2014)
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    return z ^ (z >> 31);
  }
  int find(uint64_t k) const {
    for (size_t s = mix(k) & mask_;; s = (s + 1) & mask_) {
      if (slots_[s].key == k) return slots_[s].node;
      if (slots_[s].key == kEmpty) return -1;
    }
  }
  int64_t coord(double v, int axis) const {  // level-0 cell coordinate, clamped to the key range
    const double u = std::floor((v - origin_[axis]) * inv_h_);
    const double lim = double(kOffset - 1);
    if (!(u == u)) return 0;  // NaN: any cell; the caller's distance tests reject it
    return int64_t(std::clamp(u, -lim, lim));
  }
  int64_t coord_of(const Vec3& p, int axis) const { return coord(p[axis], axis); }
  Range range0(const Vec3& lo, const Vec3& hi) const {
    Range R;
    for (int a = 0; a < 3; ++a) {
      R.lo[a] = coord(lo[a], a);
      R.hi[a] = coord(hi[a], a);
    }
    return R;
  }
  // The inflated cell of (level, c): lower corner and edge length.
  void frame(int level, const int64_t c[3], Vec3& base, double& size) const {
    const double s = h_ * double(int64_t(1) << level);
    for (int a = 0; a < 3; ++a) base[a] = origin_[a] + double(c[a]) * s - pad_;
    size = s + 2.0 * pad_;
  }
  void node_box(const Node& n, const Vec3& base, double size, Vec3& lo, Vec3& hi) const {
    for (int a = 0; a < 3; ++a) {
      lo[a] = base[a] + double(n.lo[a]) * size;
      hi[a] = base[a] + double(n.hi[a]) * size;
    }
  }

  // Level-0 cells inside the dense box: their reserved node (nodes_[d]), else -1.
  int64_t dense_index(int64_t i, int64_t j, int64_t k) const {
    const int64_t a = i - dlo_[0], b = j - dlo_[1], c = k - dlo_[2];
    if (a < 0 || b < 0 || c < 0 || a >= dn_[0] || b >= dn_[1] || c >= dn_[2]) return -1;
    return (a * dn_[1] + b) * dn_[2] + c;
  }
  int find_cell(int level, int64_t i, int64_t j, int64_t k) const {
    if (level == 0) {
      const int64_t d = dense_index(i, j, k);
      if (d >= 0) return nodes_[d].level == 0 ? static_cast<int>(d) : -1;
    }
    return find(key(level, i, j, k));
  }
  // All cache lines of a cell: its entries follow the box and count.
  void prefetch_node(int n) const {
    const char* p = reinterpret_cast<const char*>(&nodes_[n]);
    for (size_t off = 0; off < sizeof(Node); off += 64) __builtin_prefetch(p + off);
  }
  int create(int level, int64_t i, int64_t j, int64_t k);
  void destroy(int level, int64_t i, int64_t j, int64_t k, int node);
  void table_insert(uint64_t k, int node);
  void table_erase(uint64_t k);
  void grow_table();
  // Sets node n's box to the union of its entries (level 0) or of its children's boxes.
  void recompute_box(int n, int level, const int64_t c[3]);
  void recompute_flat(int n, const int64_t c[3], Geometry geom);
  // Every change of a cell's flat or planar state (set_cell_plane at level 0, assign_flat for the
  // parent in flat_changed) and every creation or removal of a cell (create, destroy) calls
  // flat_changed: it settles the masks of the 27 cells of its level around it and the flat flag of
  // its parent (outside bulk insertion, whose end_bulk settles them all). assign_flat: true when
  // the flag changed.
  void flat_changed(int level, const int64_t c[3]);
  int flat_axis_from_children(int level, const int64_t c[3], double& plane) const;
  uint32_t hood_of(int n, int level, const int64_t c[3]) const;
  // A level-0 cell's planar state from its triangles (axis -1: not planar), and whether it is flat.
  struct CellPlane {
    int axis = -1;
    double coord = 0.0;
    bool full = false;
    double cover[4] = {0, 0, 0, 0};
  };
  CellPlane plane_of(const Node& node, const int64_t c[3], Geometry geom) const;
  // Whether a level-0 cell's planar state (axis, plane, cover) is pl's.
  static bool holds_plane(const Node& node, const CellPlane& pl);
  void set_cell_plane(int n, const int64_t c[3], const CellPlane& pl);
  static bool assign_flat(Node& node, int axis, double coord);  // level > 0
  // The plane_hood and plane_pairs of planar level-0 cell n at c, from the cells around it.
  void plane_masks(int n, const int64_t c[3], uint32_t& hood, uint64_t& pairs) const;
  // Calls visit(node, c) for every cell of one level: level 0's dense block by position, the hashed
  // cells by key.
  template <class Visit>
  void for_each_cell(int level, Visit&& visit) const;

  // The flat bookkeeping of level-0 cell n after its triangle t changed to corners g (t stays in
  // the cell): O(1) when t lies in no axis-aligned plane (the cell cannot be flat), else exact.
  void update_flat(int n, const int64_t c[3], const TriangleCorners& g, Geometry geom);
  // Where insert() or move() last registered triangle t, read by move() without touching any cell.
  struct Placement {
    Vec3 held_lo, held_hi;  // every entry of t holds this box clipped to its cell
    int32_t lo[3], hi[3];   // the level-0 range of t's padded corner box
    uint64_t cells = 0;     // the cells of that range listing t, as bits in loop order; 0: none
                            // recorded (range over kMoveCells cells)
    double slack = 0.0;     // m: t was registered grown by this (0 or kMoveSlack cells)
  };
  static bool in_range(const Range& R, int64_t i, int64_t j, int64_t k) {
    return i >= R.lo[0] && i <= R.hi[0] && j >= R.lo[1] && j <= R.hi[1] && k >= R.lo[2] && k <= R.hi[2];
  }
  // erase() for move's re-binning: the cells of range `back` marked in back_cells get t again
  // next, in no axis plane, so insert() settles their flat flags.
  void erase(int t, const TriangleCorners& g, Geometry geom, const Range& back, uint64_t back_cells);
  static uint64_t range_bit(const Range& R, int64_t i, int64_t j, int64_t k) {
    return uint64_t(1) << (((i - R.lo[0]) * (R.hi[1] - R.lo[1] + 1) + (j - R.lo[1])) * (R.hi[2] - R.lo[2] + 1) +
                           (k - R.lo[2]));
  }
  // The one rule for where a triangle is listed (insert, erase, move and audit follow it): grown by
  // its slack (listing_slack), its registered range is the level-0 range of its corner box
  // (returned in lo, hi, not grown) padded by pad_ + slack; it is listed in every cell of that range
  // when the range is one cell, else in those it overlaps grown by the slack.
  double listing_slack(const TriangleCorners& g) const;
  Range registered_range(const TriangleCorners& g, Vec3& lo, Vec3& hi, double& slack) const;
  // Calls visit(i, j, k, c, base, size) for each cell of R listing a triangle with corners g grown
  // by slack, in loop order (c = {i, j, k}; base, size: the inflated cell); stops when visit returns
  // false.
  template <class Visit>
  bool for_each_listing_cell(const Range& R, const TriangleCorners& g, double slack, Visit&& visit) const;
  // The cells of R listing a triangle with corners g grown by slack (R.count() <= kMoveCells), as
  // range bits.
  uint64_t cells_of(const Range& R, const TriangleCorners& g, double slack) const;
  // Calls visit(i, j, k, c) for each cell that lists t now: those of its placement record, or, for
  // a triangle over more than kMoveCells cells (registered again at every move), those of its
  // corners g by the rule above.
  template <class Visit>
  void for_each_registered_cell(int t, const TriangleCorners& g, Visit&& visit) const;
  // Throws std::length_error when t's box (lo, hi) lies outside the cell keys' range.
  void check_range(int t, const Vec3& lo, const Vec3& hi) const;
  // Grows the content boxes of level-0 cell n (coordinates c) and of its ancestors, and the mesh
  // box, to hold the entry box (lo, hi) (16-bit fractions of the cell); stops at the first
  // ancestor that holds it.
  void grow_upwards(int n, const int64_t c[3], const uint16_t lo[3], const uint16_t hi[3]);
  void grow_box(int n, int level, const int64_t c[3], const Vec3& lo, const Vec3& hi);

  class Found;
  // The level-0 nodes of the cells of R (-1 where none), their memory prefetched; R.count() <= kDirect.
  void lookup0(const Range& R, int* node) const;
  template <class Prefetch, class Visit>
  void scan0(const Range& R, const Vec3& x, double r, double slack, Found& found, Prefetch& prefetch,
             Visit& visit) const;
  // The level-0 range of the ball (x, r) grown by the queries' slack (returned), clipped to the
  // mesh's box; false when the index is empty or the ball misses it.
  bool ball_range0(const Vec3& x, double r, double& slack, Range& R) const {
    if (live_nodes_ == 0) return false;
    slack = pad_ + 1e-9 * r;
    Vec3 lo, hi;
    if (!ball_box_clip(x, r, root_lo_, root_hi_, slack, lo, hi)) return false;
    R = range0(lo, hi);
    return true;
  }
  // Calls cell(node, cc) for each level-0 cell of R that exists (node: lookup0's), in loop order;
  // true as soon as one returns true.
  template <class Cell>
  bool each_cell0(const Range& R, const int* node, Cell&& cell) const;
  // Calls hit(t) for each entry of level-0 node n (cell cc) whose box lies within sqrt(reach2) of
  // x, in the cell's order; true as soon as a hit returns true.
  template <class Hit>
  bool cell_entries_within(const Node& n, const int64_t cc[3], const Vec3& x, double reach2, Hit&& hit) const;
  template <class Prefetch, class Visit>
  void scan(int level, const Range& R, const Vec3& x, double r, double slack, Found& found, Prefetch& prefetch,
            Visit& visit) const;

  double h_ = 0.0, inv_h_ = 0.0, pad_ = 0.0;
  Vec3 origin_ = Vec3::Zero();
  int levels_ = 1;
  std::vector<Node, HugePageAllocator<Node>> nodes_;
  std::vector<int> free_nodes_;
  std::vector<Slot, HugePageAllocator<Slot>> slots_;
  int64_t dlo_[3] = {0, 0, 0}, dn_[3] = {0, 0, 0};  // the dense box (level-0 cell coordinates)
  size_t mask_ = 0, used_slots_ = 0;
  size_t live_nodes_ = 0;
  bool bulk_ = false;
  size_t moves_in_place_ = 0, moves_rebinned_ = 0;
  std::vector<Placement> placement_;  // by triangle id
  Vec3 root_lo_ = Vec3::Zero(), root_hi_ = Vec3::Zero();  // grows only: a conservative mesh box
};

// The triangles a query has found so far (each once), on the stack for typical queries.
class TriangleGrid::Found {
 public:
  Found() = default;
  Found(const Found&) = delete;
  Found& operator=(const Found&) = delete;
  bool add(int t) {  // false if already there
    if (n_ < kLinear) {
      for (int k = 0; k < n_; ++k)
        if (data_[k] == t) return false;
    } else {
      // Past kLinear triangles (the large balls of collapse mode's validity checks find 30-100) a
      // linear search costs n^2 / 2 compares a query: look the id up in a hash set instead.
      if (table_.empty()) rehash();
      if (!hash_insert(t)) return false;
    }
    if (n_ == cap_) grow();
    data_[n_++] = t;
    if (n_ > kLinear && 2 * n_ > static_cast<int>(table_.size())) rehash();
    return true;
  }
  int size() const { return n_; }
  int operator[](int k) const { return data_[k]; }

 private:
  void grow() {
    std::vector<int> bigger(2 * static_cast<size_t>(cap_));
    std::copy(data_, data_ + n_, bigger.begin());
    heap_.swap(bigger);
    data_ = heap_.data();
    cap_ *= 2;
  }
  static constexpr int kLinear = 16;
  static size_t slot_of(int t, size_t mask) { return (static_cast<uint32_t>(t) * 2654435761u) & mask; }
  bool hash_insert(int t) {  // false if already there
    const size_t mask = table_.size() - 1;
    for (size_t k = slot_of(t, mask);; k = (k + 1) & mask) {
      if (table_[k] == t) return false;
      if (table_[k] < 0) {
        table_[k] = t;
        return true;
      }
    }
  }
  void rehash() {  // a table at least 4x the ids held, holding them all
    size_t size = 64;
    while (size < 4 * static_cast<size_t>(n_ + 1)) size *= 2;
    table_.assign(size, -1);
    for (int k = 0; k < n_; ++k) hash_insert(data_[k]);
  }
  int local_[64];
  std::vector<int> heap_, table_;
  int* data_ = local_;
  int n_ = 0, cap_ = 64;
};

template <class Prefetch, class Visit>
void TriangleGrid::query(const Vec3& x, double r, Prefetch&& prefetch, Visit&& visit) const {
  double slack;
  Range R;
  if (!ball_range0(x, r, slack, R)) return;
  Found found;
  if (R.count() <= kDirect) {
    scan0(R, x, r, slack, found, prefetch, visit);
    return;
  }
  // Start at the level whose cells are at least the ball's diameter: at most 2 per axis.
  int level = 1;
  while (level < levels_ - 1 && h_ * double(int64_t(1) << level) < 2.0 * r) ++level;
  Range RL;
  for (int a = 0; a < 3; ++a) {
    RL.lo[a] = R.lo[a] >> level;
    RL.hi[a] = R.hi[a] >> level;
  }
  scan(level, RL, x, r, slack, found, prefetch, visit);
}

template <class Visit>
void TriangleGrid::for_each_cell(int level, Visit&& visit) const {
  if (level == 0)
    for (int64_t i = 0; i < dn_[0]; ++i)
      for (int64_t j = 0; j < dn_[1]; ++j)
        for (int64_t k = 0; k < dn_[2]; ++k) {
          const int64_t c[3] = {dlo_[0] + i, dlo_[1] + j, dlo_[2] + k};
          const int64_t d = dense_index(c[0], c[1], c[2]);
          if (nodes_[d].level == 0) visit(static_cast<int>(d), c);
        }
  const uint64_t field = (uint64_t(1) << kBits) - 1;
  for (const Slot& sl : slots_) {
    if (sl.key == kEmpty || int(sl.key >> (3 * kBits)) != level) continue;
    const int64_t c[3] = {int64_t((sl.key >> (2 * kBits)) & field) - kOffset, int64_t((sl.key >> kBits) & field) - kOffset,
                          int64_t(sl.key & field) - kOffset};
    visit(sl.node, c);
  }
}

inline void TriangleGrid::lookup0(const Range& R, int* node) const {
  uint64_t keys[kDirect];
  int64_t slot[kDirect];  // >= 0: hash slot; < 0: -1 - reserved node
  int c = 0;
  for (int64_t i = R.lo[0]; i <= R.hi[0]; ++i)
    for (int64_t j = R.lo[1]; j <= R.hi[1]; ++j)
      for (int64_t k = R.lo[2]; k <= R.hi[2]; ++k, ++c) {
        const int64_t d = dense_index(i, j, k);
        if (d >= 0) {
          slot[c] = -1 - d;
          prefetch_node(static_cast<int>(d));
        } else {
          keys[c] = key(0, i, j, k);
          slot[c] = static_cast<int64_t>(mix(keys[c]) & mask_);
          __builtin_prefetch(&slots_[slot[c]]);
        }
      }
  const int ncell = c;
  for (c = 0; c < ncell; ++c) {
    node[c] = -1;
    if (slot[c] < 0) {
      const int64_t d = -1 - slot[c];
      if (nodes_[d].level == 0) node[c] = static_cast<int>(d);
      continue;  // already prefetched
    }
    for (size_t s = static_cast<size_t>(slot[c]);; s = (s + 1) & mask_) {
      if (slots_[s].key == keys[c]) { node[c] = slots_[s].node; break; }
      if (slots_[s].key == kEmpty) break;
    }
    if (node[c] >= 0) prefetch_node(node[c]);
  }
}

template <class Prefetch>
TriangleGrid::FlatQuery TriangleGrid::query_flat(const Vec3& x, double r, int* ids, int& nids, int max_ids, int& axis,
                                                 double& coord, Prefetch&& prefetch) const {
  nids = 0;
  axis = -1;
  double slack;
  Range R;
  if (!ball_range0(x, r, slack, R)) return FlatQuery::Nothing;
  if (R.count() > kDirect) return FlatQuery::General;
  int node[kDirect];
  lookup0(R, node);
  const double reach2 = (r + slack) * (r + slack);
  int c = 0;
  for (int64_t i = R.lo[0]; i <= R.hi[0]; ++i)
    for (int64_t j = R.lo[1]; j <= R.hi[1]; ++j)
      for (int64_t k = R.lo[2]; k <= R.hi[2]; ++k, ++c) {
        if (node[c] < 0) continue;
        const Node& n = nodes_[node[c]];
        const int64_t cc[3] = {i, j, k};
        Vec3 base, blo, bhi;
        double size;
        frame(0, cc, base, size);
        node_box(n, base, size, blo, bhi);
        if (box_distance2(x, blo, bhi) > reach2) continue;
        if (n.flat_axis < 0) return FlatQuery::General;
        if (axis < 0) {
          axis = n.flat_axis;
          coord = n.plane_coord;
        } else if (n.flat_axis != axis || n.plane_coord != coord) {
          return FlatQuery::General;
        }
      }
  if (axis < 0) return FlatQuery::Nothing;
  // The cell holding the projection of x onto the plane, and its triangles whose boxes hold it.
  Vec3 p = x;
  p[axis] = coord;
  const int64_t pc[3] = {coord_of(p, 0), coord_of(p, 1), coord_of(p, 2)};
  for (int a = 0; a < 3; ++a)
    if (pc[a] < R.lo[a] || pc[a] > R.hi[a]) return FlatQuery::General;
  const int at = int(((pc[0] - R.lo[0]) * (R.hi[1] - R.lo[1] + 1) + (pc[1] - R.lo[1])) * (R.hi[2] - R.lo[2] + 1) +
                     (pc[2] - R.lo[2]));
  if (node[at] < 0 || nodes_[node[at]].flat_axis != axis) return FlatQuery::General;
  const Node& n = nodes_[node[at]];
  Vec3 base;
  double size;
  frame(0, pc, base, size);
  const Vec3 u = (p - base) / size;
  const double tol = slack / size;
  for (int e = 0; e < n.count; ++e) {
    const Entry& en = n.entry(e);
    bool inside = true;
    for (int a = 0; a < 3 && inside; ++a)
      inside = en.lo[a] * (1.0 / kQuant) - tol <= u[a] && u[a] <= en.hi[a] * (1.0 / kQuant) + tol;
    if (!inside) continue;
    if (nids == max_ids) return FlatQuery::General;
    ids[nids++] = en.tri;
    prefetch(en.tri);
  }
  return nids > 0 ? FlatQuery::Plane : FlatQuery::General;
}

template <class Prefetch, class Visit>
void TriangleGrid::scan0(const Range& R, const Vec3& x, double r, double slack, Found& found, Prefetch& prefetch,
                         Visit& visit) const {
  // Passes over the cells so that the memory accesses of one pass overlap instead of chaining:
  // the cells (and their hash slots), then the triangles found in them.
  int node[kDirect];
  lookup0(R, node);
  const double reach2 = (r + slack) * (r + slack);
  const int first = found.size();
  each_cell0(R, node, [&](const Node& n, const int64_t cc[3]) {
    return cell_entries_within(n, cc, x, reach2, [&](int t) {
      if (found.add(t)) prefetch(t);
      return false;
    });
  });
  for (int f = first; f < found.size(); ++f) visit(found[f]);
}

template <class Cell>
bool TriangleGrid::each_cell0(const Range& R, const int* node, Cell&& cell) const {
  int c = 0;
  for (int64_t i = R.lo[0]; i <= R.hi[0]; ++i)
    for (int64_t j = R.lo[1]; j <= R.hi[1]; ++j)
      for (int64_t k = R.lo[2]; k <= R.hi[2]; ++k, ++c) {
        if (node[c] < 0) continue;
        const int64_t cc[3] = {i, j, k};
        if (cell(nodes_[node[c]], cc)) return true;
      }
  return false;
}

template <class Hit>
bool TriangleGrid::cell_entries_within(const Node& n, const int64_t cc[3], const Vec3& x, double reach2,
                                       Hit&& hit) const {
  Vec3 base, lo, hi;
  double size;
  frame(0, cc, base, size);
  node_box(n, base, size, lo, hi);
  if (box_distance2(x, lo, hi) > reach2) return false;
  // The ball in this cell's fractions: entries whose boxes it cannot reach are skipped without
  // touching their triangles.
  const double inv = 1.0 / size;
  const Vec3 u = (x - base) * inv;
  const double ur2 = reach2 * inv * inv, ur = std::sqrt(ur2);
  // The ball's box in the entries' 16-bit units: integer compares reject most entries.
  int32_t qlo[3], qhi[3];
  for (int a = 0; a < 3; ++a) {
    qlo[a] = static_cast<int32_t>(std::clamp(std::floor((u[a] - ur) * kQuant), -1.0, kQuant + 1.0));
    qhi[a] = static_cast<int32_t>(std::clamp(std::ceil((u[a] + ur) * kQuant), -1.0, kQuant + 1.0));
  }
  for (int e = 0; e < n.count; ++e) {
    const Entry& en = n.entry(e);
    if ((en.hi[0] < qlo[0]) | (en.lo[0] > qhi[0]) | (en.hi[1] < qlo[1]) | (en.lo[1] > qhi[1]) |
        (en.hi[2] < qlo[2]) | (en.lo[2] > qhi[2]))
      continue;
    double d2 = 0.0;
    for (int a = 0; a < 3; ++a) {
      const double elo = en.lo[a] * (1.0 / kQuant), ehi = en.hi[a] * (1.0 / kQuant);
      const double d = u[a] < elo ? elo - u[a] : (u[a] > ehi ? u[a] - ehi : 0.0);
      d2 += d * d;
    }
    if (d2 <= ur2 && hit(en.tri)) return true;
  }
  return false;
}

inline bool TriangleGrid::any_within(const Vec3& x, double r) const {
  double slack;
  Range R;
  if (!ball_range0(x, r, slack, R)) return false;
  if (R.count() > kDirect) {  // a ball of many cells: the full query (rare for a sphere's reach)
    bool any = false;
    query(x, r, [&](int) { any = true; });
    return any;
  }
  int node[kDirect];
  lookup0(R, node);
  const double reach2 = (r + slack) * (r + slack);
  return each_cell0(R, node, [&](const Node& n, const int64_t cc[3]) {
    return cell_entries_within(n, cc, x, reach2, [](int) { return true; });
  });
}

template <class Prefetch, class Visit>
void TriangleGrid::scan(int level, const Range& R, const Vec3& x, double r, double slack, Found& found,
                        Prefetch& prefetch, Visit& visit) const {
  for (int64_t i = R.lo[0]; i <= R.hi[0]; ++i)
    for (int64_t j = R.lo[1]; j <= R.hi[1]; ++j)
      for (int64_t k = R.lo[2]; k <= R.hi[2]; ++k) {
        const int n = find_cell(level, i, j, k);
        if (n < 0) continue;
        const int64_t c[3] = {i, j, k};
        Vec3 base, lo, hi, clo, chi;
        double size;
        frame(level, c, base, size);
        node_box(nodes_[n], base, size, lo, hi);
        if (!ball_box_clip(x, r, lo, hi, slack, clo, chi)) continue;
        // The part of the ball in this cell's contents, in level-0 cells, kept inside this cell.
        Range R0 = range0(clo, chi);
        for (int a = 0; a < 3; ++a) {
          R0.lo[a] = std::max(R0.lo[a], c[a] << level);
          R0.hi[a] = std::min(R0.hi[a], ((c[a] + 1) << level) - 1);
        }
        if (R0.lo[0] > R0.hi[0] || R0.lo[1] > R0.hi[1] || R0.lo[2] > R0.hi[2]) continue;
        if (R0.count() <= kDirect) {  // always at level 1: at most its 8 children
          scan0(R0, x, r, slack, found, prefetch, visit);
        } else {
          Range RC;
          for (int a = 0; a < 3; ++a) {
            RC.lo[a] = R0.lo[a] >> (level - 1);
            RC.hi[a] = R0.hi[a] >> (level - 1);
          }
          scan(level - 1, RC, x, r, slack, found, prefetch, visit);
        }
      }
}

}  // namespace tw
