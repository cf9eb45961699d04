#include "triangle_grid.h"

#include <limits>
#include <stdexcept>
#include <string>

namespace tw {

namespace {

// Fractions of a cell, rounded outward so that decoded boxes contain the exact ones.
float frac_down(double u) {
  float f = static_cast<float>(std::clamp(u, 0.0, 1.0));
  if (double(f) > u) f = std::nextafter(f, -1.0f);
  return std::max(f, 0.0f);
}
float frac_up(double u) {
  float f = static_cast<float>(std::clamp(u, 0.0, 1.0));
  if (double(f) < u) f = std::nextafter(f, 2.0f);
  return std::min(f, 1.0f);
}
uint16_t quant_down(double u) { return static_cast<uint16_t>(std::clamp(std::floor(u * 65535.0), 0.0, 65535.0)); }
uint16_t quant_up(double u) { return static_cast<uint16_t>(std::clamp(std::ceil(u * 65535.0), 0.0, 65535.0)); }

// Area of the part of the 2D triangle (p0, p1, p2) inside the rectangle [lo, hi] (Sutherland and
// Hodgman 1974 clipping against the four sides, then the shoelace formula).
// With bounds: the clipped part's bounding rectangle is grown to hold it (bounds: u_lo, u_hi, v_lo,
// v_hi; a crossing point lies exactly on its side).
double clipped_area(const double (*tri)[2], const double lo[2], const double hi[2], double* bounds = nullptr) {
  double poly[16][2], next[16][2];
  int n = 3;
  for (int k = 0; k < 3; ++k) {
    poly[k][0] = tri[k][0];
    poly[k][1] = tri[k][1];
  }
  for (int side = 0; side < 4 && n > 0; ++side) {
    const int a = side % 2;             // axis of this side
    const bool upper = side >= 2;
    const double bound = upper ? hi[a] : lo[a];
    auto in = [&](const double* q) { return upper ? q[a] <= bound : q[a] >= bound; };
    int m = 0;
    for (int k = 0; k < n; ++k) {
      const double* cur = poly[k];
      const double* prev = poly[(k + n - 1) % n];
      const bool ci = in(cur), pi = in(prev);
      if (ci != pi) {  // the edge crosses the side: add the crossing point
        const double s = (bound - prev[a]) / (cur[a] - prev[a]);
        next[m][a] = bound;
        next[m][1 - a] = prev[1 - a] + s * (cur[1 - a] - prev[1 - a]);
        ++m;
      }
      if (ci) {
        next[m][0] = cur[0];
        next[m][1] = cur[1];
        ++m;
      }
    }
    n = m;
    for (int k = 0; k < n; ++k) {
      poly[k][0] = next[k][0];
      poly[k][1] = next[k][1];
    }
  }
  double area2 = 0.0;
  for (int k = 0; k < n; ++k) {
    const double* q0 = poly[k];
    const double* q1 = poly[(k + 1) % n];
    area2 += q0[0] * q1[1] - q1[0] * q0[1];
    if (bounds)
      for (int a = 0; a < 2; ++a) {
        bounds[2 * a] = std::min(bounds[2 * a], q0[a]);
        bounds[2 * a + 1] = std::max(bounds[2 * a + 1], q0[a]);
      }
  }
  return 0.5 * std::abs(area2);
}

void corners_box(const TriangleCorners& g, Vec3& lo, Vec3& hi) {
  lo = g.a.cwiseMin(g.b).cwiseMin(g.c);
  hi = g.a.cwiseMax(g.b).cwiseMax(g.c);
}

// The box (tlo, thi) clipped to the inflated cell (base, size), as 16-bit fractions rounded outward.
void quantise_box(const Vec3& tlo, const Vec3& thi, const Vec3& base, double size, uint16_t lo[3], uint16_t hi[3]) {
  const Vec3 blo = tlo.cwiseMax(base), bhi = thi.cwiseMin(base + Vec3::Constant(size));
  const double inv = 1.0 / size;
  for (int a = 0; a < 3; ++a) {
    lo[a] = quant_down((blo[a] - base[a]) * inv);
    hi[a] = quant_up((bhi[a] - base[a]) * inv);
  }
}

// Does the triangle g overlap the closed box [lo, hi]? A corner inside answers at once (the common
// case of a small triangle in a few cells); else the separating-axis test. insert(), erase(), move()
// and audit() all decide with this one predicate, so they agree on every cell.
bool cell_overlap(const TriangleCorners& g, const Vec3& lo, const Vec3& hi) {
  auto inside = [&](const Vec3& p) { return (lo.array() <= p.array()).all() && (p.array() <= hi.array()).all(); };
  return inside(g.a) || inside(g.b) || inside(g.c) || triangle_box_overlap(g.a, g.b, g.c, lo, hi);
}

}  // namespace

void TriangleGrid::reset(double cell_size_m, const Vec3& origin, int levels) {
  if (!(cell_size_m > 0.0) || !std::isfinite(cell_size_m))
    throw std::invalid_argument("triangle mesh: grid cell size must be a finite number > 0 (got " +
                                std::to_string(cell_size_m) + ")");
  h_ = cell_size_m;
  inv_h_ = 1.0 / cell_size_m;
  // Cells are registered inflated by pad_ so that rounding in cell bounds never loses a triangle.
  pad_ = 1e-7 * cell_size_m;
  origin_ = origin;
  levels_ = std::clamp(levels, 1, kBits - 1);
  nodes_.clear();
  free_nodes_.clear();
  slots_.assign(64, Slot{kEmpty, -1});
  mask_ = slots_.size() - 1;
  used_slots_ = 0;
  live_nodes_ = 0;
  bulk_ = false;
  moves_in_place_ = moves_rebinned_ = 0;
  placement_.clear();
  for (int a = 0; a < 3; ++a) dlo_[a] = dn_[a] = 0;
  const double inf = std::numeric_limits<double>::infinity();
  root_lo_ = Vec3::Constant(inf);
  root_hi_ = Vec3::Constant(-inf);
}

int TriangleGrid::create(int level, int64_t i, int64_t j, int64_t k) {
  const int64_t d = level == 0 ? dense_index(i, j, k) : -1;
  int n;
  if (d >= 0) {
    n = static_cast<int>(d);  // its reserved place
  } else if (!free_nodes_.empty()) {
    n = free_nodes_.back();
    free_nodes_.pop_back();
  } else {
    n = static_cast<int>(nodes_.size());
    nodes_.emplace_back();
  }
  Node& node = nodes_[n];
  node.count = 0;
  node.level = level;
  node.flat_axis = -1;
  node.flat_hood = 0;
  node.plane_axis = -1;
  node.plane_hood = 0;
  node.plane_pairs = 0;
  node.plane_coord = 0.0;
  node.more.clear();
  for (int a = 0; a < 3; ++a) {
    node.lo[a] = 1.0f;  // empty until grown
    node.hi[a] = 0.0f;
  }
  if (d < 0) table_insert(key(level, i, j, k), n);
  ++live_nodes_;
  if (!bulk_) {  // a cell that is not flat (yet): its neighbours lose their hoods, its parent its flag
    const int64_t c[3] = {i, j, k};
    flat_changed(level, c);
  }
  return n;
}

void TriangleGrid::destroy(int level, int64_t i, int64_t j, int64_t k, int n) {
  const bool reserved = level == 0 && dense_index(i, j, k) >= 0;
  if (!reserved) table_erase(key(level, i, j, k));
  nodes_[n].level = -1;
  nodes_[n].count = 0;
  nodes_[n].flat_axis = -1;
  nodes_[n].flat_hood = 0;
  nodes_[n].plane_axis = -1;
  nodes_[n].plane_hood = 0;
  nodes_[n].plane_pairs = 0;
  std::vector<Entry>().swap(nodes_[n].more);
  if (!reserved) free_nodes_.push_back(n);
  --live_nodes_;
  if (!bulk_) {  // the cell is gone: its neighbours may gain their hoods, its parent its flag
    const int64_t c[3] = {i, j, k};
    flat_changed(level, c);
  }
}

void TriangleGrid::table_insert(uint64_t k, int node) {
  if (2 * (used_slots_ + 1) > slots_.size()) grow_table();
  size_t s = mix(k) & mask_;
  while (slots_[s].key != kEmpty) s = (s + 1) & mask_;
  slots_[s] = Slot{k, node};
  ++used_slots_;
}

void TriangleGrid::grow_table() {
  // Doubling the hash table re-inserts its keys (amortised O(1) per insertion); the cells and
  // their lists are untouched.
  std::vector<Slot, HugePageAllocator<Slot>> old;
  old.swap(slots_);
  slots_.assign(old.size() * 2, Slot{kEmpty, -1});
  mask_ = slots_.size() - 1;
  for (const Slot& o : old) {
    if (o.key == kEmpty) continue;
    size_t s = mix(o.key) & mask_;
    while (slots_[s].key != kEmpty) s = (s + 1) & mask_;
    slots_[s] = o;
  }
}

void TriangleGrid::table_erase(uint64_t k) {
  size_t i = mix(k) & mask_;
  while (slots_[i].key != k) {
    if (slots_[i].key == kEmpty) return;
    i = (i + 1) & mask_;
  }
  // Backward-shift deletion keeps linear probing correct without tombstones (Knuth, TAOCP vol. 3,
  // section 6.4, algorithm R).
  for (size_t j = (i + 1) & mask_; slots_[j].key != kEmpty; j = (j + 1) & mask_) {
    const size_t home = mix(slots_[j].key) & mask_;
    const bool movable = (i <= j) ? (home <= i || home > j) : (home <= i && home > j);
    if (movable) {
      slots_[i] = slots_[j];
      i = j;
    }
  }
  slots_[i] = Slot{kEmpty, -1};
  --used_slots_;
}

void TriangleGrid::grow_box(int n, int level, const int64_t c[3], const Vec3& lo, const Vec3& hi) {
  Vec3 base;
  double size;
  frame(level, c, base, size);
  Node& node = nodes_[n];
  for (int a = 0; a < 3; ++a) {
    node.lo[a] = std::min(node.lo[a], frac_down((lo[a] - base[a]) / size));
    node.hi[a] = std::max(node.hi[a], frac_up((hi[a] - base[a]) / size));
  }
}

void TriangleGrid::recompute_box(int n, int level, const int64_t c[3]) {
  Node& node = nodes_[n];
  for (int a = 0; a < 3; ++a) {
    node.lo[a] = 1.0f;
    node.hi[a] = 0.0f;
  }
  if (level == 0) {
    for (int k = 0; k < node.count; ++k)
      for (int a = 0; a < 3; ++a) {
        const Entry& e = node.entry(k);
        node.lo[a] = std::min(node.lo[a], frac_down(e.lo[a] / kQuant));
        node.hi[a] = std::max(node.hi[a], frac_up(e.hi[a] / kQuant));
      }
    return;
  }
  for (int di = 0; di < 2; ++di)
    for (int dj = 0; dj < 2; ++dj)
      for (int dk = 0; dk < 2; ++dk) {
        const int64_t cc[3] = {2 * c[0] + di, 2 * c[1] + dj, 2 * c[2] + dk};
        const int ch = find_cell(level - 1, cc[0], cc[1], cc[2]);
        if (ch < 0) continue;
        Vec3 base, lo, hi;
        double size;
        frame(level - 1, cc, base, size);
        node_box(nodes_[ch], base, size, lo, hi);
        grow_box(n, level, c, lo, hi);
      }
}

void TriangleGrid::recompute_flat(int n, const int64_t c[3], Geometry geom) {
  const CellPlane pl = plane_of(nodes_[n], c, geom);
  set_cell_plane(n, c, pl);
}

void TriangleGrid::set_cell_plane(int n, const int64_t c[3], const CellPlane& pl) {
  Node& node = nodes_[n];
  const int flat = pl.full ? pl.axis : -1;
  const bool same = node.flat_axis == flat && holds_plane(node, pl);
  node.flat_axis = flat;
  node.plane_axis = pl.axis;
  node.plane_coord = pl.axis >= 0 ? pl.coord : 0.0;
  for (int k = 0; k < 4; ++k) node.cover[k] = pl.axis >= 0 ? pl.cover[k] : 0.0;
  if (!same && !bulk_) flat_changed(0, c);
}

bool TriangleGrid::holds_plane(const Node& node, const CellPlane& pl) {
  if (node.plane_axis != pl.axis) return false;
  if (pl.axis < 0) return true;
  if (node.plane_coord != pl.coord) return false;
  for (int k = 0; k < 4; ++k)
    if (node.cover[k] != pl.cover[k]) return false;
  return true;
}

bool TriangleGrid::assign_flat(Node& node, int axis, double coord) {
  const bool same = node.flat_axis == axis && (axis < 0 || node.plane_coord == coord);
  node.flat_axis = axis;
  if (axis >= 0) node.plane_coord = coord;
  return !same;
}

void TriangleGrid::flat_changed(int level, const int64_t c[3]) {
  // The masks of the cell's level around it (its own included) read its flags and its presence.
  for (int64_t i = c[0] - 1; i <= c[0] + 1; ++i)
    for (int64_t j = c[1] - 1; j <= c[1] + 1; ++j)
      for (int64_t k = c[2] - 1; k <= c[2] + 1; ++k) {
        const int n = find_cell(level, i, j, k);
        const int64_t d[3] = {i, j, k};
        if (n < 0) continue;
        if (level == 0) plane_masks(n, d, nodes_[n].plane_hood, nodes_[n].plane_pairs);
        else nodes_[n].flat_hood = hood_of(n, level, d);
      }
  // So does its parent's flag (and so on up while a flag changes).
  if (level + 1 >= levels_) return;
  const int64_t pc[3] = {c[0] >> 1, c[1] >> 1, c[2] >> 1};
  const int p = find_cell(level + 1, pc[0], pc[1], pc[2]);
  if (p < 0) return;
  double plane = 0.0;
  const int axis = flat_axis_from_children(level + 1, pc, plane);
  if (assign_flat(nodes_[p], axis, plane) && !bulk_) flat_changed(level + 1, pc);
}

int TriangleGrid::flat_axis_from_children(int level, const int64_t c[3], double& plane) const {
  int axis = -1;
  bool covered[2][2] = {{false, false}, {false, false}};  // the square's quarters, by in-plane child
  for (int d = 0; d < 8; ++d) {
    const int64_t o[3] = {d >> 2 & 1, d >> 1 & 1, d & 1};
    const int ch = find_cell(level - 1, 2 * c[0] + o[0], 2 * c[1] + o[1], 2 * c[2] + o[2]);
    if (ch < 0) continue;
    const Node& child = nodes_[ch];
    if (child.flat_axis < 0) return -1;
    if (axis < 0) {
      axis = child.flat_axis;
      plane = child.plane_coord;
    } else if (child.flat_axis != axis || child.plane_coord != plane) {
      return -1;
    }
    covered[o[(axis + 1) % 3]][o[(axis + 2) % 3]] = true;
  }
  return axis >= 0 && covered[0][0] && covered[0][1] && covered[1][0] && covered[1][1] ? axis : -1;
}

uint32_t TriangleGrid::hood_of(int n, int level, const int64_t c[3]) const {
  const Node& node = nodes_[n];
  if (node.flat_axis < 0) return 0;
  uint32_t mask = 0;
  for (int64_t i = -1; i <= 1; ++i)
    for (int64_t j = -1; j <= 1; ++j)
      for (int64_t k = -1; k <= 1; ++k) {
        const int m = find_cell(level, c[0] + i, c[1] + j, c[2] + k);
        if (m < 0 || (nodes_[m].flat_axis == node.flat_axis && nodes_[m].plane_coord == node.plane_coord))
          mask |= uint32_t(1) << hood_bit(i, j, k);
      }
  return mask;
}

TriangleGrid::CellPlane TriangleGrid::plane_of(const Node& node, const int64_t c[3], Geometry geom) const {
  CellPlane pl;
  if (node.count == 0) return pl;
  // The axis along which the first triangle is flat (all three corners share that coordinate).
  const TriangleCorners& g0 = geom(node.entry(0).tri);
  const int axis = plane_axis_of(g0);
  if (axis < 0) return pl;
  const double plane = g0.a[axis];
  const int u = (axis + 1) % 3, v = (axis + 2) % 3;
  const double s = h_;
  const double lo[2] = {origin_[u] + double(c[u]) * s, origin_[v] + double(c[v]) * s};
  const double hi[2] = {origin_[u] + double(c[u] + 1) * s, origin_[v] + double(c[v] + 1) * s};
  // Every triangle in the plane first (cheap, and what usually fails), then the coverage.
  for (int e = 1; e < node.count; ++e) {
    const TriangleCorners& g = geom(node.entry(e).tri);
    if (g.a[axis] != plane || g.b[axis] != plane || g.c[axis] != plane) return pl;
  }
  const double inf = std::numeric_limits<double>::infinity();
  double bounds[4] = {inf, -inf, inf, -inf};
  double covered = 0.0;
  for (int e = 0; e < node.count; ++e) {
    const TriangleCorners& g = geom(node.entry(e).tri);
    const double tri[3][2] = {{g.a[u], g.a[v]}, {g.b[u], g.b[v]}, {g.c[u], g.c[v]}};
    covered += clipped_area(tri, lo, hi, bounds);
  }
  // Covered exactly once (a manifold surface has no overlapping triangles); 1e-9: rounding of the
  // clipped areas. Flat: the whole square; planar: the rectangle that bounds the covered part.
  const double rect = bounds[1] > bounds[0] && bounds[3] > bounds[2] ? (bounds[1] - bounds[0]) * (bounds[3] - bounds[2]) : 0.0;
  if (!(rect > 0.0) || std::abs(covered - rect) > 1e-9 * s * s) return pl;
  pl.axis = axis;
  pl.coord = plane;
  pl.full = !(std::abs(covered - s * s) > 1e-9 * s * s);
  for (int k = 0; k < 4; ++k) pl.cover[k] = bounds[k];
  return pl;
}

void TriangleGrid::plane_masks(int n, const int64_t c[3], uint32_t& hood, uint64_t& pairs) const {
  hood = 0;
  pairs = 0;
  const Node& node = nodes_[n];
  const int axis = node.plane_axis;
  if (axis < 0) return;
  const int u = (axis + 1) % 3, v = (axis + 2) % 3;
  const double inf = std::numeric_limits<double>::infinity();
  // The layer's 3 x 3 cells: present and planar in this plane, with their covers and clips (the
  // cover's sides, open where it reaches its cell's side: a neighbour's cover may go on there).
  bool planar[9] = {}, absent[9] = {};
  double cover[9][4], clip[9][4];
  for (int64_t i = -1; i <= 1; ++i)
    for (int64_t j = -1; j <= 1; ++j)
      for (int64_t k = -1; k <= 1; ++k) {
        const int64_t d[3] = {c[0] + i, c[1] + j, c[2] + k}, off[3] = {i, j, k};
        const int m = find_cell(0, d[0], d[1], d[2]);
        const bool same = m >= 0 && planar_in(nodes_[m], axis, node.plane_coord);
        if (off[axis] != 0) {
          if (m < 0) hood |= uint32_t(1) << hood_bit(i, j, k);
          continue;
        }
        if (m < 0 || same) hood |= uint32_t(1) << hood_bit(i, j, k);
        const int q = int(3 * (off[u] + 1) + (off[v] + 1));
        absent[q] = m < 0;
        planar[q] = same;
        if (!same) continue;
        const double side[4] = {origin_[u] + double(d[u]) * h_, origin_[u] + double(d[u] + 1) * h_,
                                origin_[v] + double(d[v]) * h_, origin_[v] + double(d[v] + 1) * h_};
        for (int s = 0; s < 4; ++s) {
          cover[q][s] = nodes_[m].cover[s];
          clip[q][s] = cover[q][s] == side[s] ? (s % 2 == 0 ? -inf : inf) : cover[q][s];
        }
      }
  auto inside = [&](int a, int b) {  // cover a within clip b
    return cover[a][0] >= clip[b][0] && cover[a][1] <= clip[b][1] && cover[a][2] >= clip[b][2] && cover[a][3] <= clip[b][3];
  };
  for (int a = 0; a < 9; ++a)
    for (int b = a + 1; b < 9; ++b) {
      const bool ok = absent[a] || absent[b] || (planar[a] && planar[b] && inside(a, b) && inside(b, a));
      if (ok) pairs |= uint64_t(1) << pair_bit(a, b);
    }
}

void TriangleGrid::end_bulk(Geometry geom) {
  // Every level-0 cell's flat flag, then each level's from the one below, then (all flags known)
  // every cell's hood.
  for_each_cell(0, [&](int n, const int64_t c[3]) { recompute_flat(n, c, geom); });
  for (int l = 1; l < levels_; ++l)
    for_each_cell(l, [&](int n, const int64_t c[3]) {
      double plane = 0.0;
      const int axis = flat_axis_from_children(l, c, plane);
      assign_flat(nodes_[n], axis, plane);
    });
  for_each_cell(0, [&](int n, const int64_t c[3]) { plane_masks(n, c, nodes_[n].plane_hood, nodes_[n].plane_pairs); });
  for (int l = 1; l < levels_; ++l)
    for_each_cell(l, [&](int n, const int64_t c[3]) { nodes_[n].flat_hood = hood_of(n, l, c); });
  bulk_ = false;
}

bool TriangleGrid::cell_prism(int axis, const Vec3& p, Vec3& lo, Vec3& hi, PrismCache& cache) const {
  if (live_nodes_ == 0) return false;
  int64_t c[3];
  for (int a = 0; a < 3; ++a) c[a] = coord_of(p, a);
  const uint64_t cell_key = key(axis, c[0], c[1], c[2]);  // the level field holds the axis here
  if (const auto it = cache.cells.find(cell_key); it != cache.cells.end()) {
    lo = it->second.lo;
    hi = it->second.hi;
    return it->second.ok;
  }
  PrismCache::Prism& out = cache.cells[cell_key];
  out.ok = false;
  const int home = find_cell(0, c[0], c[1], c[2]);
  const double plane = p[axis];
  if (home < 0 || !planar_in(nodes_[home], axis, plane)) return false;
  const int ax[2] = {(axis + 1) % 3, (axis + 2) % 3};
  const int64_t layer = c[axis];
  const int reach = 2 * kPrismCells + 1;  // layers a column is read across the plane, each way
  // The nearest layers above and below a cell of the plane's layer that hold surface (reach + 1:
  // none within reach).
  auto column = [&](int64_t i, int64_t j) {
    int64_t d[3];
    d[ax[0]] = i;
    d[ax[1]] = j;
    const uint64_t k = key(axis, d[ax[0]], d[ax[1]], layer);
    if (const auto it = cache.columns.find(k); it != cache.columns.end()) return it->second;
    std::pair<int, int> near{reach + 1, reach + 1};
    for (int s = 0; s < 2; ++s)
      for (int o = 1; o <= reach; ++o) {
        d[axis] = layer + (s == 0 ? o : -o);
        const int n = find_cell(0, d[0], d[1], d[2]);
        if (n >= 0 && nodes_[n].count > 0) {
          (s == 0 ? near.first : near.second) = o;
          break;
        }
      }
    cache.columns.emplace(k, near);
    return near;
  };
  // A cut side moves this far past the cell's side, so that coord() leaves the cell out.
  const double eps = 1e-9 * h_;
  const double* cover = nodes_[home].cover;
  const double keep[2][2] = {{cover[0], cover[1]}, {cover[2], cover[3]}};  // never cut into
  double R[2][2], B[2] = {plane - 2.0 * kPrismCells * h_, plane + 2.0 * kPrismCells * h_};
  for (int d = 0; d < 2; ++d) {
    R[d][0] = keep[d][0] - kPrismCells * h_;
    R[d][1] = keep[d][1] + kPrismCells * h_;
  }
  // Cuts the square sq off R on the side that keeps most of R; false when every side cuts the cover.
  auto cut_off = [&](const double sq[2][2]) {
    double best = -1.0;
    int best_d = -1, best_s = 0;
    for (int d = 0; d < 2; ++d)
      for (int s = 0; s < 2; ++s) {
        const double side = s == 0 ? sq[d][1] + eps : sq[d][0] - eps;  // new lo / new hi
        if (s == 0 ? side > keep[d][0] : side < keep[d][1]) continue;
        double kept[2][2] = {{R[0][0], R[0][1]}, {R[1][0], R[1][1]}};
        kept[d][s] = side;
        const double area = (kept[0][1] - kept[0][0]) * (kept[1][1] - kept[1][0]);
        if (area > best) best = area, best_d = d, best_s = s;
      }
    if (best_d < 0) return false;
    R[best_d][best_s] = best_s == 0 ? sq[best_d][1] + eps : sq[best_d][0] - eps;
    return true;
  };
  // Each pass reads every column P reaches and makes at most one cut; a pass without one proves P.
  for (int pass = 0; pass < 64; ++pass) {
    bool cut = false;
    const int64_t i0 = coord(R[0][0], ax[0]), i1 = coord(R[0][1], ax[0]);
    const int64_t j0 = coord(R[1][0], ax[1]), j1 = coord(R[1][1], ax[1]);
    const int64_t above = coord(B[1], axis) - layer, below = layer - coord(B[0], axis);
    for (int64_t i = i0; i <= i1 && !cut; ++i)
      for (int64_t j = j0; j <= j1 && !cut; ++j) {
        // The cell's square, as plane_of() bounds it, and P's part of it.
        const double sq[2][2] = {{origin_[ax[0]] + double(i) * h_, origin_[ax[0]] + double(i + 1) * h_},
                                 {origin_[ax[1]] + double(j) * h_, origin_[ax[1]] + double(j + 1) * h_}};
        const auto [up, down] = column(i, j);
        if (up <= above || down <= below) {
          // Surface above or below within P: cut the column off in the plane, or else stop P short
          // of that layer.
          if (cut_off(sq)) {
            cut = true;
            continue;
          }
          if (up <= above) B[1] = origin_[axis] + double(layer + up) * h_ - eps;
          if (down <= below) B[0] = origin_[axis] + double(layer - down + 1) * h_ + eps;
          cut = true;
          continue;
        }
        double part[2][2];
        for (int d = 0; d < 2; ++d) {
          part[d][0] = std::max(R[d][0], sq[d][0]);
          part[d][1] = std::min(R[d][1], sq[d][1]);
        }
        if (!(part[0][0] < part[0][1] && part[1][0] < part[1][1])) continue;  // P only touches it
        int64_t d3[3];
        d3[ax[0]] = i;
        d3[ax[1]] = j;
        d3[axis] = layer;
        const int n = find_cell(0, d3[0], d3[1], d3[2]);
        const Node* node = n >= 0 && nodes_[n].count > 0 ? &nodes_[n] : nullptr;
        if (node && planar_in(*node, axis, plane)) {
          // Planar in this plane: P's part must lie in its cover; cut P back to it where it does not.
          for (int d = 0; d < 2; ++d) {
            if (node->cover[2 * d] > part[d][0]) R[d][0] = node->cover[2 * d], cut = true;
            if (node->cover[2 * d + 1] < part[d][1]) R[d][1] = node->cover[2 * d + 1], cut = true;
          }
          if (cut && !(R[0][0] <= keep[0][0] && R[0][1] >= keep[0][1] && R[1][0] <= keep[1][0] && R[1][1] >= keep[1][1]))
            return false;
          continue;
        }
        // Other surface, or none.
        if (!cut_off(sq)) return false;
        cut = true;
      }
    if (!cut) {
      if (!(B[0] < plane && plane < B[1])) return false;
      lo[axis] = B[0];
      hi[axis] = B[1];
      for (int d = 0; d < 2; ++d) {
        lo[ax[d]] = R[d][0];
        hi[ax[d]] = R[d][1];
      }
      out = {true, lo, hi};
      return true;
    }
  }
  return false;
}

size_t TriangleGrid::flat_cell_count() const {
  size_t n = 0;
  for (const Node& node : nodes_) n += node.level == 0 && node.flat_axis >= 0;
  return n;
}

void TriangleGrid::check_range(int t, const Vec3& tlo, const Vec3& thi) const {
  for (int a = 0; a < 3; ++a) {
    const double ulo = std::floor((tlo[a] - pad_ - origin_[a]) * inv_h_);
    const double uhi = std::floor((thi[a] + pad_ - origin_[a]) * inv_h_);
    if (!(ulo > -double(kOffset - 1) && uhi < double(kOffset - 1)))
      throw std::length_error(
          "triangle mesh: triangle " + std::to_string(t) + " lies more than " + std::to_string(kOffset - 1) +
          " grid cells of " + std::to_string(h_) +
          " m from the mesh origin (or has a non-finite vertex); rebuild the mesh index with a larger cell size");
  }
}

double TriangleGrid::listing_slack(const TriangleCorners& g) const {
  // Triangles in an axis plane may make flat cells, whose flags must stay exact: no slack.
  return in_axis_plane(g) ? 0.0 : kMoveSlack * h_;
}

TriangleGrid::Range TriangleGrid::registered_range(const TriangleCorners& g, Vec3& lo, Vec3& hi, double& slack) const {
  corners_box(g, lo, hi);
  slack = listing_slack(g);
  const Vec3 grow = Vec3::Constant(pad_ + slack);
  return range0(lo - grow, hi + grow);
}

template <class Visit>
bool TriangleGrid::for_each_listing_cell(const Range& R, const TriangleCorners& g, double slack, Visit&& visit) const {
  const bool single = R.count() == 1;
  const Vec3 grow = Vec3::Constant(slack);
  for (int64_t i = R.lo[0]; i <= R.hi[0]; ++i)
    for (int64_t j = R.lo[1]; j <= R.hi[1]; ++j)
      for (int64_t k = R.lo[2]; k <= R.hi[2]; ++k) {
        const int64_t c[3] = {i, j, k};
        Vec3 base;
        double size;
        frame(0, c, base, size);
        if (!single && !cell_overlap(g, base - grow, base + Vec3::Constant(size) + grow)) continue;
        if (!visit(i, j, k, c, base, size)) return false;
      }
  return true;
}

template <class Visit>
void TriangleGrid::for_each_registered_cell(int t, const TriangleCorners& g, Visit&& visit) const {
  const Placement* place = static_cast<size_t>(t) < placement_.size() ? &placement_[t] : nullptr;
  if (place && place->cells != 0) {
    Range R;
    for (int a = 0; a < 3; ++a) R.lo[a] = place->lo[a], R.hi[a] = place->hi[a];
    for (int64_t i = R.lo[0]; i <= R.hi[0]; ++i)
      for (int64_t j = R.lo[1]; j <= R.hi[1]; ++j)
        for (int64_t k = R.lo[2]; k <= R.hi[2]; ++k)
          if (place->cells & range_bit(R, i, j, k)) {
            const int64_t c[3] = {i, j, k};
            visit(i, j, k, c);
          }
    return;
  }
  Vec3 tlo, thi;
  double slack;
  const Range R = registered_range(g, tlo, thi, slack);
  for_each_listing_cell(R, g, slack, [&](int64_t i, int64_t j, int64_t k, const int64_t* c, const Vec3&, double) {
    visit(i, j, k, c);
    return true;
  });
}

void TriangleGrid::insert(int t, const TriangleCorners& g, Geometry geom) {
  Vec3 tlo, thi;
  double slack;
  const Range R = registered_range(g, tlo, thi, slack);
  check_range(t, tlo - Vec3::Constant(slack), thi + Vec3::Constant(slack));
  if (static_cast<size_t>(t) >= placement_.size()) placement_.resize(static_cast<size_t>(t) + 1);
  Placement& place = placement_[t];
  place.held_lo = tlo - Vec3::Constant(slack);
  place.held_hi = thi + Vec3::Constant(slack);
  place.cells = 0;
  // Only a recorded range can skip moves: erase() of a triangle over more cells lists its cells
  // from its corners, which must then be those it was registered with.
  place.slack = R.count() <= kMoveCells ? slack : 0.0;
  for (int a = 0; a < 3; ++a) {
    place.lo[a] = static_cast<int32_t>(R.lo[a]);
    place.hi[a] = static_cast<int32_t>(R.hi[a]);
  }
  const bool recorded = R.count() <= kMoveCells;
  for_each_listing_cell(R, g, slack, [&](int64_t i, int64_t j, int64_t k, const int64_t* c, const Vec3& base, double size) {
    if (recorded) place.cells |= range_bit(R, i, j, k);
    int n = find_cell(0, i, j, k);
    bool fresh = n < 0;
    if (fresh) n = create(0, i, j, k);
    Entry e;
    e.tri = t;
    quantise_box(place.held_lo, place.held_hi, base, size, e.lo, e.hi);
    nodes_[n].push(e);
    update_flat(n, c, g, geom);  // t in no axis plane: not flat, without looking at the others
    for (int a = 0; a < 3; ++a) {
      nodes_[n].lo[a] = std::min(nodes_[n].lo[a], frac_down(e.lo[a] / kQuant));
      nodes_[n].hi[a] = std::max(nodes_[n].hi[a], frac_up(e.hi[a] / kQuant));
    }
    Vec3 elo, ehi;  // the entry's box as decoded: what every ancestor must contain
    for (int a = 0; a < 3; ++a) {
      elo[a] = base[a] + (e.lo[a] / kQuant) * size;
      ehi[a] = base[a] + (e.hi[a] / kQuant) * size;
    }
    root_lo_ = root_lo_.cwiseMin(elo);
    root_hi_ = root_hi_.cwiseMax(ehi);
    // Ancestors: create where missing, count new children, grow their boxes.
    for (int l = 1; l < levels_; ++l) {
      const int64_t pc[3] = {i >> l, j >> l, k >> l};
      int p = find_cell(l, pc[0], pc[1], pc[2]);
      const bool pfresh = p < 0;
      if (pfresh) p = create(l, pc[0], pc[1], pc[2]);
      if (fresh) ++nodes_[p].count;
      if (!pfresh && !fresh) {
        Vec3 pb, plo, phi;
        double ps;
        frame(l, pc, pb, ps);
        node_box(nodes_[p], pb, ps, plo, phi);
        if ((plo.array() <= elo.array()).all() && (ehi.array() <= phi.array()).all()) break;
      }
      grow_box(p, l, pc, elo, ehi);
      fresh = pfresh;
    }
    return true;
  });
}

void TriangleGrid::erase(int t, const TriangleCorners& g, Geometry geom) { erase(t, g, geom, Range{}, 0); }

void TriangleGrid::erase(int t, const TriangleCorners& g, Geometry geom, const Range& back, uint64_t back_cells) {
  for_each_registered_cell(t, g, [&](int64_t i, int64_t j, int64_t k, const int64_t* c) {
    const int n = find_cell(0, i, j, k);
    if (n < 0) return;
    Node& node = nodes_[n];
    int at = -1;
    for (int e = 0; e < node.count && at < 0; ++e)
      if (node.entry(e).tri == t) at = e;
    if (at < 0) return;
    node.remove_at(at);
    bool gone = node.count == 0;
    if (gone) {
      destroy(0, i, j, k, n);
    } else {
      recompute_box(n, 0, c);
      // A cell that t comes back to in no axis plane (back_cells, move's re-binning) is not flat
      // after the insertion whatever the others are: no recomputation, which for a pristine flat
      // cell would clip every other triangle to it.
      const bool comes_back = back_cells != 0 && in_range(back, i, j, k) && (back_cells & range_bit(back, i, j, k));
      if (!bulk_ && !comes_back) recompute_flat(n, c, geom);
    }
    // Ancestors: drop the ones left empty, shrink the others' boxes until one is unchanged.
    for (int l = 1; l < levels_; ++l) {
      const int64_t pc[3] = {i >> l, j >> l, k >> l};
      const int p = find_cell(l, pc[0], pc[1], pc[2]);
      if (p < 0) break;
      if (gone && --nodes_[p].count == 0) {
        destroy(l, pc[0], pc[1], pc[2], p);
        continue;
      }
      gone = false;
      float before[6];
      for (int a = 0; a < 3; ++a) {
        before[a] = nodes_[p].lo[a];
        before[3 + a] = nodes_[p].hi[a];
      }
      recompute_box(p, l, pc);
      bool same = true;
      for (int a = 0; a < 3; ++a) same &= before[a] == nodes_[p].lo[a] && before[3 + a] == nodes_[p].hi[a];
      if (same) break;
    }
  });
  if (static_cast<size_t>(t) < placement_.size()) placement_[t] = Placement{};
}

void TriangleGrid::update_flat(int n, const int64_t c[3], const TriangleCorners& g, Geometry geom) {
  if (bulk_) return;  // end_bulk() does every cell
  // A triangle in no axis-aligned plane keeps its cell from being flat whatever the others are
  // (recompute_flat would say the same after looking at them).
  if (!in_axis_plane(g)) {
    set_cell_plane(n, c, CellPlane());
    return;
  }
  recompute_flat(n, c, geom);
}

void TriangleGrid::grow_upwards(int n, const int64_t c[3], const uint16_t lo[3], const uint16_t hi[3]) {
  // As insert() grows them: the cell's box in its own fractions, the mesh box and the ancestors'
  // boxes with the decoded entry box, up to the first ancestor that holds it.
  Vec3 base;
  double size;
  frame(0, c, base, size);
  Node& node = nodes_[n];
  Vec3 elo, ehi;
  for (int a = 0; a < 3; ++a) {
    node.lo[a] = std::min(node.lo[a], frac_down(lo[a] / kQuant));
    node.hi[a] = std::max(node.hi[a], frac_up(hi[a] / kQuant));
    elo[a] = base[a] + (lo[a] / kQuant) * size;
    ehi[a] = base[a] + (hi[a] / kQuant) * size;
  }
  root_lo_ = root_lo_.cwiseMin(elo);
  root_hi_ = root_hi_.cwiseMax(ehi);
  for (int l = 1; l < levels_; ++l) {
    const int64_t pc[3] = {c[0] >> l, c[1] >> l, c[2] >> l};
    const int p = find_cell(l, pc[0], pc[1], pc[2]);
    if (p < 0) throw std::logic_error("triangle grid: a level-0 cell lacks its level-" + std::to_string(l) + " ancestor");
    Vec3 pb, plo, phi;
    double ps;
    frame(l, pc, pb, ps);
    node_box(nodes_[p], pb, ps, plo, phi);
    if ((plo.array() <= elo.array()).all() && (ehi.array() <= phi.array()).all()) break;
    grow_box(p, l, pc, elo, ehi);
  }
}

uint64_t TriangleGrid::cells_of(const Range& R, const TriangleCorners& g, double slack) const {
  uint64_t cells = 0;
  for_each_listing_cell(R, g, slack, [&](int64_t i, int64_t j, int64_t k, const int64_t*, const Vec3&, double) {
    cells |= range_bit(R, i, j, k);
    return true;
  });
  return cells;
}

bool TriangleGrid::move(int t, const TriangleCorners& before, const TriangleCorners& after, Geometry geom) {
  if (static_cast<size_t>(t) >= placement_.size())
    throw std::logic_error("triangle grid: move: triangle " + std::to_string(t) + " is not indexed");
  Placement& place = placement_[t];
  Vec3 tlo, thi;
  double slack;
  const Range R = registered_range(after, tlo, thi, slack);
  // The same cells as recorded? (The same range, then the same overlapped cells in it.) Equal
  // ranges also keep t within the cell keys' range, which insert() checked for the recorded one.
  // after_cells: the cells insert() would list t in (0 beyond kMoveCells, never recorded).
  const uint64_t after_cells = R.count() <= kMoveCells ? cells_of(R, after, slack) : 0;
  bool same = place.cells != 0 && after_cells == place.cells;
  for (int a = 0; a < 3 && same; ++a) same = place.lo[a] == R.lo[a] && place.hi[a] == R.hi[a];
  if (!same) {  // t changes cells: re-bin it; insert() settles the flat flags of its new cells
    erase(t, before, geom, R, in_axis_plane(after) ? 0 : after_cells);
    insert(t, after, geom);
    ++moves_rebinned_;
    return false;
  }
  // Registered again in place. A triangle in no axis plane, before and after, leaves every flat
  // flag as it is: its cells were not flat (update_flat and recompute_flat saw it there) and cannot
  // become flat.
  const bool flat_unaffected = !in_axis_plane(before) && !in_axis_plane(after);
  ++moves_in_place_;
  place.held_lo = tlo - Vec3::Constant(slack);
  place.held_hi = thi + Vec3::Constant(slack);
  place.slack = slack;
  for (int64_t i = R.lo[0]; i <= R.hi[0]; ++i)
    for (int64_t j = R.lo[1]; j <= R.hi[1]; ++j)
      for (int64_t k = R.lo[2]; k <= R.hi[2]; ++k) {
        if (!(place.cells & range_bit(R, i, j, k))) continue;
        const int64_t c[3] = {i, j, k};
        const int n = find_cell(0, i, j, k);
        int at = -1;
        if (n >= 0)
          for (int e = 0; e < nodes_[n].count && at < 0; ++e)
            if (nodes_[n].entry(e).tri == t) at = e;
        if (at < 0)
          throw std::logic_error("triangle grid: move: triangle " + std::to_string(t) + " is missing from a cell");
        if (!flat_unaffected) update_flat(n, c, after, geom);
        Vec3 base;
        double size;
        frame(0, c, base, size);
        Entry& e = nodes_[n].entry(at);
        uint16_t lo[3], hi[3];
        quantise_box(place.held_lo, place.held_hi, base, size, lo, hi);
        bool changed = false;
        for (int a = 0; a < 3; ++a) changed |= lo[a] != e.lo[a] || hi[a] != e.hi[a];
        if (!changed) continue;
        for (int a = 0; a < 3; ++a) {
          e.lo[a] = lo[a];
          e.hi[a] = hi[a];
        }
        grow_upwards(n, c, lo, hi);
      }
  return true;
}

void TriangleGrid::densify() {
  if (dense()) return;
  // The level-0 cells (all hashed until now) and their coordinate box.
  const uint64_t field = (uint64_t(1) << kBits) - 1;
  auto decode = [field](uint64_t k, int64_t c[3]) {
    c[0] = int64_t((k >> (2 * kBits)) & field) - kOffset;
    c[1] = int64_t((k >> kBits) & field) - kOffset;
    c[2] = int64_t(k & field) - kOffset;
  };
  int64_t lo[3], hi[3];
  for (int a = 0; a < 3; ++a) {
    lo[a] = std::numeric_limits<int64_t>::max();
    hi[a] = std::numeric_limits<int64_t>::min();
  }
  std::vector<std::pair<uint64_t, int>> level0;
  for (const Slot& s : slots_) {
    if (s.key == kEmpty || (s.key >> (3 * kBits)) != 0) continue;
    int64_t c[3];
    decode(s.key, c);
    for (int a = 0; a < 3; ++a) {
      lo[a] = std::min(lo[a], c[a]);
      hi[a] = std::max(hi[a], c[a]);
    }
    level0.emplace_back(s.key, s.node);
  }
  if (level0.empty()) return;
  int64_t n[3];
  double total = 1.0;
  for (int a = 0; a < 3; ++a) {
    n[a] = hi[a] - lo[a] + 1;
    total *= double(n[a]);
  }
  // Worth it when at least half the box is occupied (flat and gently curved walls along the axes).
  if (total > 2.0 * double(level0.size()) + 64.0 || total > double(1 << 24)) return;
  std::vector<Node, HugePageAllocator<Node>> moved(static_cast<size_t>(total));
  for (int a = 0; a < 3; ++a) {
    dlo_[a] = lo[a];
    dn_[a] = n[a];
  }
  for (const auto& [k, node] : level0) {
    int64_t c[3];
    decode(k, c);
    moved[dense_index(c[0], c[1], c[2])] = std::move(nodes_[node]);
    nodes_[node].level = -1;
    table_erase(k);
  }
  // Upper levels follow the reserved block; their hash slots get their new indices.
  for (Slot& s : slots_) {
    if (s.key == kEmpty) continue;
    const int old = s.node;
    s.node = static_cast<int>(moved.size());
    moved.push_back(std::move(nodes_[old]));
  }
  nodes_.swap(moved);
  free_nodes_.clear();
}

size_t TriangleGrid::cell_count(int level) const {
  size_t n = 0;
  for (const Node& node : nodes_) n += node.level == level;
  return n;
}

size_t TriangleGrid::entry_count() const {
  size_t n = 0;
  for (const Node& node : nodes_)
    if (node.level == 0) n += node.count;
  return n;
}

std::string TriangleGrid::audit(Geometry geom, const std::vector<uint8_t>& live) const {
  const double tol = 1e-9 * h_;
  auto str = [](int64_t i, int64_t j, int64_t k) {
    return "(" + std::to_string(i) + ", " + std::to_string(j) + ", " + std::to_string(k) + ")";
  };
  // Every live triangle in exactly the cells of its placement record (see the header), with the box
  // of that record.
  size_t expected = 0;
  for (size_t tt = 0; tt < live.size(); ++tt) {
    if (!live[tt]) continue;
    const int t = static_cast<int>(tt);
    const TriangleCorners& g = geom(t);
    if (tt >= placement_.size()) return "triangle " + std::to_string(t) + ": no placement record";
    const Placement& place = placement_[t];
    const std::string who = "triangle " + std::to_string(t);
    Vec3 tlo, thi;
    double slack;
    const Range R = registered_range(g, tlo, thi, slack);  // what insert() would choose now
    Vec3 held_lo, held_hi;  // the box its entries hold
    if (place.cells == 0) {
      if (R.count() <= kMoveCells) return who + ": its placement record names no cells";
      if (place.slack != 0.0) return who + ": a slack for a triangle over more than kMoveCells cells";
      held_lo = tlo - Vec3::Constant(slack);
      held_hi = thi + Vec3::Constant(slack);
    } else {
      if (place.slack != 0.0 && place.slack != kMoveSlack * h_) return who + ": its slack is neither 0 nor kMoveSlack";
      if (place.slack > 0.0 && slack == 0.0) return who + ": a slack while in an axis plane";
      const double reach = 2.0 * place.slack;  // its own slack and its travel since registration
      if ((place.held_lo.array() > tlo.array() + tol).any() || (place.held_hi.array() < thi.array() - tol).any())
        return who + ": its placement record's box does not hold it";
      if ((place.held_lo.array() < tlo.array() - reach - tol).any() ||
          (place.held_hi.array() > thi.array() + reach + tol).any())
        return who + ": its placement record's box is larger than twice its slack explains";
      held_lo = place.held_lo;
      held_hi = place.held_hi;
      Range P;
      for (int a = 0; a < 3; ++a) P.lo[a] = place.lo[a], P.hi[a] = place.hi[a];
      if (place.slack == 0.0) {  // moved at every change: exactly insert()'s choice
        for (int a = 0; a < 3; ++a)
          if (P.lo[a] != R.lo[a] || P.hi[a] != R.hi[a]) return who + ": its placement record has another cell range";
        if (place.cells != cells_of(R, g, slack)) return who + ": its placement record has other cells";
      } else {  // possibly moved within its slack: every cell it overlaps, none beyond twice the slack
        Vec3 lo0, hi0;
        corners_box(g, lo0, hi0);
        const Range R0 = range0(lo0 - Vec3::Constant(pad_), hi0 + Vec3::Constant(pad_));
        bool covered = true;
        for_each_listing_cell(R0, g, 0.0, [&](int64_t i, int64_t j, int64_t k, const int64_t*, const Vec3&, double) {
          covered = i >= P.lo[0] && i <= P.hi[0] && j >= P.lo[1] && j <= P.hi[1] && k >= P.lo[2] && k <= P.hi[2] &&
                    (place.cells & range_bit(P, i, j, k));
          return covered;
        });
        if (!covered) return who + ": a cell it overlaps does not list it";
        const uint64_t near = cells_of(P, g, reach + tol);
        if ((place.cells & ~near) != 0) return who + ": listed in a cell farther than twice its slack";
      }
    }
    std::string error;
    auto fail = [&](std::string message) {
      error = std::move(message);  // later cells are skipped
    };
    for_each_registered_cell(t, g, [&](int64_t i, int64_t j, int64_t k, const int64_t* c) {
      if (!error.empty()) return;
      ++expected;
      Vec3 base;
      double size;
      frame(0, c, base, size);
      const int n = find_cell(0, i, j, k);
      const std::string where = "triangle " + std::to_string(t) + " in cell " + str(i, j, k);
      if (n < 0) return fail(where + ": the cell does not exist");
      const Node& node = nodes_[n];
      int found = 0, at = -1;
      for (int e = 0; e < node.count; ++e)
        if (node.entry(e).tri == t) ++found, at = e;
      if (found != 1) return fail(where + ": listed " + std::to_string(found) + " times");
      const Entry& en = node.entry(at);
      // What insert() or move() stores: the held box clipped to the cell.
      uint16_t lo[3], hi[3];
      quantise_box(held_lo, held_hi, base, size, lo, hi);
      Vec3 elo, ehi;
      for (int a = 0; a < 3; ++a) {
        if (en.lo[a] != lo[a] || en.hi[a] != hi[a]) return fail(where + ": its box is not the placement box");
        if (node.lo[a] > frac_down(en.lo[a] / kQuant) || node.hi[a] < frac_up(en.hi[a] / kQuant))
          return fail(where + ": the cell's box does not hold it");
        elo[a] = base[a] + (en.lo[a] / kQuant) * size;
        ehi[a] = base[a] + (en.hi[a] / kQuant) * size;
      }
      if ((elo.array() < root_lo_.array() - tol).any() || (ehi.array() > root_hi_.array() + tol).any())
        return fail(where + ": the mesh box does not hold it");
      for (int l = 1; l < levels_; ++l) {
        const int64_t pc[3] = {i >> l, j >> l, k >> l};
        const int p = find_cell(l, pc[0], pc[1], pc[2]);
        if (p < 0) return fail(where + ": no level-" + std::to_string(l) + " ancestor");
        Vec3 pb, plo, phi;
        double ps;
        frame(l, pc, pb, ps);
        node_box(nodes_[p], pb, ps, plo, phi);
        if ((elo.array() < plo.array() - tol).any() || (ehi.array() > phi.array() + tol).any())
          return fail(where + ": its level-" + std::to_string(l) + " ancestor's box does not hold it");
      }
    });
    if (!error.empty()) return error;
  }
  if (entry_count() != expected)
    return std::to_string(entry_count()) + " entries in the cells, " + std::to_string(expected) +
           " expected from the live triangles";
  // Flat and planar flags of every level-0 cell from its triangles, flat flags of every higher cell
  // from its children (as audited just before), then every cell's masks (which read the flags
  // around it).
  std::string bad;
  for (int l = 0; l < levels_ && bad.empty(); ++l)
    for_each_cell(l, [&](int n, const int64_t c[3]) {
      const Node& node = nodes_[n];
      double plane = 0.0;
      int axis = -1;
      const std::string where = "level-" + std::to_string(l) + " cell " + str(c[0], c[1], c[2]);
      if (l == 0) {
        const CellPlane pl = plane_of(node, c, geom);
        axis = pl.full ? pl.axis : -1;
        plane = pl.coord;
        if (bad.empty() && !holds_plane(node, pl))
          bad = where + ": planar axis " + std::to_string(node.plane_axis) + ", expected " + std::to_string(pl.axis) +
                " (or another cover)";
      } else {
        axis = flat_axis_from_children(l, c, plane);
      }
      if (bad.empty() && (axis != node.flat_axis || (axis >= 0 && plane != node.plane_coord)))
        bad = where + ": flat axis " + std::to_string(node.flat_axis) + ", expected " + std::to_string(axis);
    });
  for (int l = 0; l < levels_ && bad.empty(); ++l)
    for_each_cell(l, [&](int n, const int64_t c[3]) {
      if (!bad.empty()) return;
      const std::string where = "level-" + std::to_string(l) + " cell " + str(c[0], c[1], c[2]);
      if (l == 0) {
        uint32_t hood;
        uint64_t pairs;
        plane_masks(n, c, hood, pairs);
        if (nodes_[n].plane_hood != hood || nodes_[n].plane_pairs != pairs)
          bad = where + ": plane masks " + std::to_string(nodes_[n].plane_hood) + "/" +
                std::to_string(nodes_[n].plane_pairs) + ", expected " + std::to_string(hood) + "/" + std::to_string(pairs);
      } else if (nodes_[n].flat_hood != hood_of(n, l, c)) {
        bad = where + ": flat hood " + std::to_string(nodes_[n].flat_hood) + ", expected " + std::to_string(hood_of(n, l, c));
      }
    });
  return bad;
}

}  // namespace tw
