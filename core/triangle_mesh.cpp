#include "triangle_mesh.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

namespace tw {

namespace {

// A vector with inline storage: contact queries run concurrently and must not allocate in the
// common case (a handful of touched triangles).
template <class T, int N>
class SmallVec {
 public:
  SmallVec() = default;
  SmallVec(const SmallVec&) = delete;
  SmallVec& operator=(const SmallVec&) = delete;
  void push_back(const T& v) {
    if (n_ == cap_) grow();
    data_[n_++] = v;
  }
  int size() const { return n_; }
  bool empty() const { return n_ == 0; }
  T& operator[](int i) { return data_[i]; }
  const T& operator[](int i) const { return data_[i]; }
  T* begin() { return data_; }
  T* end() { return data_ + n_; }

 private:
  void grow() {
    std::vector<T> bigger(2 * static_cast<size_t>(cap_));
    std::copy(data_, data_ + n_, bigger.begin());
    heap_.swap(bigger);
    data_ = heap_.data();
    cap_ *= 2;
  }
  T local_[N];
  std::vector<T> heap_;
  T* data_ = local_;
  int n_ = 0, cap_ = N;
};

// One triangle within reach of the sphere.
struct Hit {
  int tri;
  int v[3];        // its vertex ids
  TriFeature feature;
  Vec3 point;      // closest point (body frame)
  double dist;     // |x - point|
  Vec3 side;       // face normal turned towards the sphere centre (zero when edge-on)
};

// A local minimum of the distance: a contact candidate.
struct Candidate {
  int hit;         // the hit it came from
  int min_tri;     // smallest triangle id among the triangles it lies on
  Vec3 point, normal;
  double overlap;
  int kind;        // 0 face, 1 edge, 2 corner (prefers faces on exact ties)
};

struct DisjointSets {
  SmallVec<int, 16> parent;
  explicit DisjointSets(int n) {
    for (int i = 0; i < n; ++i) parent.push_back(i);
  }
  int root(int i) {
    while (parent[i] != i) i = parent[i] = parent[parent[i]];
    return i;
  }
  void join(int a, int b) {
    a = root(a);
    b = root(b);
    if (a != b) parent[std::max(a, b)] = std::min(a, b);
  }
};

bool has_vertex(const int* tri, int v) { return tri[0] == v || tri[1] == v || tri[2] == v; }

bool shares_vertex(const int* a, const int* b) {
  return has_vertex(b, a[0]) || has_vertex(b, a[1]) || has_vertex(b, a[2]);
}

}  // namespace

TriangleMesh::TriangleMesh(std::vector<Vec3> vertices, std::vector<Vec3i> triangles,
                           const TriangleMeshOptions& options)
    : vertices_(std::move(vertices)), triangles_(std::move(triangles)) {
  set_patch_angle(options.patch_angle_rad);
  flat_cells_ = options.flat_cells;
  for (size_t v = 0; v < vertices_.size(); ++v)
    if (!vertices_[v].allFinite())
      throw std::invalid_argument("triangle mesh: vertex " + std::to_string(v) + " has a non-finite coordinate");
  for (size_t t = 0; t < triangles_.size(); ++t) check_triangle(triangles_[t], ("triangle " + std::to_string(t)).c_str());
  const size_t n = triangles_.size();
  alive_.assign(n, 1);
  live_count_ = static_cast<int>(n);
  rec_.resize(n);
  incident_.assign(vertices_.size(), {});
  for (size_t t = 0; t < n; ++t) {
    update_geometry(static_cast<int>(t));
    for (int k = 0; k < 3; ++k) incident_[triangles_[t][k]].push_back(static_cast<int>(t));
  }
  index_all(options.cell_size_m);
}

void TriangleMesh::set_patch_angle(double rad) {
  if (!(rad >= 0.0 && rad < 0.5 * M_PI))
    throw std::invalid_argument("triangle mesh: patch_angle_rad must be in [0, pi/2) (got " + std::to_string(rad) + ")");
  patch_angle_ = rad;
  patch_cos_ = std::cos(rad);
}

void TriangleMesh::check_triangle(const Vec3i& tri, const char* what) const {
  const int nv = vertex_count();
  for (int k = 0; k < 3; ++k)
    if (tri[k] < 0 || tri[k] >= nv)
      throw std::invalid_argument(std::string("triangle mesh: ") + what + " uses vertex " + std::to_string(tri[k]) +
                                  ", expected an index in [0, " + std::to_string(nv) + ")");
  if (tri[0] == tri[1] || tri[1] == tri[2] || tri[0] == tri[2])
    throw std::invalid_argument(std::string("triangle mesh: ") + what + " repeats a vertex (" + std::to_string(tri[0]) +
                                ", " + std::to_string(tri[1]) + ", " + std::to_string(tri[2]) +
                                "); expected three different vertices");
}

void TriangleMesh::update_geometry(int t) {
  const Vec3i& tri = triangles_[t];
  Record& rec = rec_[t];
  for (int k = 0; k < 3; ++k) rec.v[k] = tri[k];
  set_geometry(rec, TriangleCorners{vertices_[tri[0]], vertices_[tri[1]], vertices_[tri[2]]});
}

void TriangleMesh::set_geometry(Record& rec, const TriangleCorners& corners) {
  TriangleCorners& g = rec.g;
  g = corners;
  const Vec3 n = cross(g.b - g.a, g.c - g.a);
  const double len = n.norm();
  const double longest2 = std::max({(g.b - g.a).squaredNorm(), (g.c - g.b).squaredNorm(), (g.a - g.c).squaredNorm()});
  // Zero area (or a sliver thinner than rounding can resolve): no face of its own; its edges belong
  // to its neighbours as well, so skipping it loses no contact.
  rec.degenerate = !(len > 1e-12 * longest2);
  rec.n = rec.degenerate ? Vec3::Zero() : Vec3(n / len);
  rec.plane_axis = static_cast<int8_t>(rec.degenerate ? -1 : TriangleGrid::plane_axis_of(g));
}

double TriangleMesh::choose_cell_size() const {
  std::vector<double> extent;
  extent.reserve(live_count_);
  for (int t = 0; t < triangle_slots(); ++t) {
    if (!alive_[t]) continue;
    const TriangleCorners& g = rec_[t].g;
    const Vec3 lo = g.a.cwiseMin(g.b).cwiseMin(g.c), hi = g.a.cwiseMax(g.b).cwiseMax(g.c);
    extent.push_back((hi - lo).maxCoeff());
  }
  if (extent.empty()) return 1.0;
  std::vector<double> sorted = extent;
  std::nth_element(sorted.begin(), sorted.begin() + sorted.size() / 2, sorted.end());
  double h = sorted[sorted.size() / 2];
  if (!(h > 0.0)) h = *std::max_element(extent.begin(), extent.end());
  if (!(h > 0.0)) return 1.0;
  // Cells of two typical triangle sizes: a sphere touching a surface reaches one to four cells,
  // each listing a dozen triangles whose boxes are tested in place.
  h *= 2.0;
  // A few very large triangles (long slivers across flat faces of CAD exports) would fill
  // (extent / h)^2 cells each: enlarge h until registrations stay within 16 per triangle.
  auto registrations = [&](double cell) {
    double n = 0.0;
    for (double e : extent) n += (std::ceil(e / cell) + 1.0) * (std::ceil(e / cell) + 1.0);
    return n;
  };
  while (registrations(h) > 16.0 * double(extent.size())) h *= 1.25;
  return h;
}

void TriangleMesh::index_all(double cell_size_m) {
  if (live_count_ == 0 && !(cell_size_m > 0.0)) {
    grid_ = TriangleGrid();  // sized by the first triangle added
    return;
  }
  double h = cell_size_m > 0.0 ? cell_size_m : choose_cell_size();
  Vec3 lo = Vec3::Zero(), hi = Vec3::Zero();
  bool any = false;
  for (int t = 0; t < triangle_slots(); ++t) {
    if (!alive_[t]) continue;
    const TriangleCorners& g = rec_[t].g;
    const Vec3 tlo = g.a.cwiseMin(g.b).cwiseMin(g.c), thi = g.a.cwiseMax(g.b).cwiseMax(g.c);
    lo = any ? Vec3(lo.cwiseMin(tlo)) : tlo;
    hi = any ? Vec3(hi.cwiseMax(thi)) : thi;
    any = true;
  }
  const double extent = (hi - lo).maxCoeff();
  // Cell keys hold 2^18 cells each way from the origin; leave room for the mesh to grow.
  h = std::max(h, extent / double(1 << 16));
  int levels = 2;
  while (levels < 18 && h * double(int64_t(1) << (levels - 1)) < extent) ++levels;
  // Offset the lattice from the mesh's box by an irrational-looking fraction of a cell, so that
  // axis-aligned faces and regular vertex rows of generated meshes do not lie on cell boundaries
  // (they would be registered in the cells on both sides).
  grid_.reset(h, lo - Vec3::Constant(0.381966 * h), levels + 1);
  grid_.begin_bulk();
  for (int t = 0; t < triangle_slots(); ++t)
    if (alive_[t]) {
      grid_.insert(t, rec_[t].g, geometry());
      registered(t);
    }
  grid_.densify();
  grid_.end_bulk(geometry());
  build_flat_patches();
}

void TriangleMesh::build_flat_patches() {
  drop_flat_patches();
  if (!flat_cells_ || grid_.empty()) return;
  std::vector<FlatPatch> patches(rec_.size());
  size_t built = 0;
  TriangleGrid::PrismCache cache;
  for (int t = 0; t < triangle_slots(); ++t) {
    const Record& rec = rec_[t];
    if (!alive_[t] || rec.degenerate || rec.plane_axis < 0) continue;
    const int axis = rec.plane_axis, u = (axis + 1) % 3, v = (axis + 2) % 3;
    const Vec3* corner[3] = {&rec.g.a, &rec.g.b, &rec.g.c};
    double tlo[2], thi[2];
    for (int d = 0; d < 2; ++d) {
      const int a = d == 0 ? u : v;
      tlo[d] = std::min({rec.g.a[a], rec.g.b[a], rec.g.c[a]});
      thi[d] = std::max({rec.g.a[a], rec.g.b[a], rec.g.c[a]});
    }
    // The prism of the cell under the triangle's centroid, if it holds the triangle.
    Vec3 centre = (rec.g.a + rec.g.b + rec.g.c) / 3.0, lo, hi;
    centre[axis] = rec.g.a[axis];
    if (!grid_.cell_prism(axis, centre, lo, hi, cache)) continue;
    if (!(lo[u] <= tlo[0] && hi[u] >= thi[0] && lo[v] <= tlo[1] && hi[v] >= thi[1])) continue;
    FlatPatch& p = patches[t];
    // Inward to float: a box test passed in float coordinates is passed in the exact box.
    for (int a = 0; a < 3; ++a) {
      p.lo[a] = static_cast<float>(lo[a]);
      if (double(p.lo[a]) < lo[a]) p.lo[a] = std::nextafter(p.lo[a], std::numeric_limits<float>::infinity());
      p.hi[a] = static_cast<float>(hi[a]);
      if (double(p.hi[a]) > hi[a]) p.hi[a] = std::nextafter(p.hi[a], -std::numeric_limits<float>::infinity());
    }
    // The corners' turn in (u, v) orients the edge normals into the triangle.
    const double turn = (rec.g.b[u] - rec.g.a[u]) * (rec.g.c[v] - rec.g.a[v]) -
                        (rec.g.b[v] - rec.g.a[v]) * (rec.g.c[u] - rec.g.a[u]);
    const double sense = turn > 0.0 ? 1.0 : -1.0;
    for (int k = 0; k < 3; ++k) {
      const Vec3& A = *corner[k];
      const Vec3& B = *corner[(k + 1) % 3];
      const double du = B[u] - A[u], dv = B[v] - A[v], len = std::hypot(du, dv);
      p.edge[k][0] = -sense * dv / len;
      p.edge[k][1] = sense * du / len;
      p.edge[k][2] = -(p.edge[k][0] * A[u] + p.edge[k][1] * A[v]);
    }
    p.n = rec.n;
    p.plane = rec.g.a[axis];
    ++built;
  }
  if (built == 0) return;
  patches_ = std::move(patches);
  patches_ready_ = true;
  patch_count_ = built;
}

bool TriangleMesh::flat_patch_box(int t, Vec3& lo, Vec3& hi) const {
  if (!patches_ready_ || t < 0 || t >= int(patches_.size())) return false;
  const FlatPatch& p = patches_[t];
  if (!(p.lo[0] <= p.hi[0])) return false;
  for (int a = 0; a < 3; ++a) lo[a] = p.lo[a], hi[a] = p.hi[a];
  return true;
}

size_t TriangleMesh::flat_patch_count() const { return patch_count_; }

void TriangleMesh::rebuild_index(double cell_size_m) { index_all(cell_size_m); }

void TriangleMesh::registered(int t) {
  rec_[t].slack = grid_.slack(t);
  rec_[t].travel = 0.0;
}

TriangleGrid::Geometry TriangleMesh::geometry() const {
  return TriangleGrid::Geometry{this, [](const void* self, int t) -> const TriangleCorners& {
                                  return static_cast<const TriangleMesh*>(self)->rec_[t].g;
                                }};
}

int TriangleMesh::add_vertex(const Vec3& x) {
  if (!x.allFinite()) throw std::invalid_argument("triangle mesh: add_vertex: non-finite coordinate");
  vertices_.push_back(x);
  incident_.emplace_back();
  return vertex_count() - 1;
}

int TriangleMesh::add_triangle(const Vec3i& tri) {
  check_triangle(tri, "add_triangle");
  drop_flat_patches();
  ++triangles_added_;
  int t;
  if (!free_slots_.empty()) {
    t = free_slots_.back();
    free_slots_.pop_back();
    triangles_[t] = tri;
    alive_[t] = 1;
  } else {
    t = triangle_slots();
    triangles_.push_back(tri);
    alive_.push_back(1);
    rec_.emplace_back();
  }
  update_geometry(t);
  for (int k = 0; k < 3; ++k) incident_[tri[k]].push_back(t);
  ++live_count_;
  if (grid_.cell_size() == 0.0) {
    // First triangle of a mesh built empty: size the grid from it.
    index_all(0.0);
  } else {
    grid_.insert(t, rec_[t].g, geometry());
    registered(t);
  }
  return t;
}

void TriangleMesh::remove_triangle(int t) {
  if (t < 0 || t >= triangle_slots() || !alive_[t])
    throw std::invalid_argument("triangle mesh: remove_triangle: " + std::to_string(t) + " is not a live triangle");
  drop_flat_patches();
  grid_.erase(t, rec_[t].g, geometry());
  for (int k = 0; k < 3; ++k) {
    auto& inc = incident_[triangles_[t][k]];
    inc.erase(std::find(inc.begin(), inc.end(), t));
  }
  alive_[t] = 0;
  --live_count_;
  free_slots_.push_back(t);
}

void TriangleMesh::move_vertex(int v, const Vec3& x) { move_vertices({v}, {x}); }

namespace {
std::atomic<uint64_t> next_window{1};
}  // namespace

uint64_t TriangleMesh::start_window() {
  window_ = next_window.fetch_add(1, std::memory_order_relaxed);
  window_travel_m_ = 0.0;
  window_added_from_ = triangles_added_;
  return window_;
}

double TriangleMesh::travel_since(uint64_t token) const {
  return token != 0 && token == window_ ? window_travel_m_ : std::numeric_limits<double>::infinity();
}

int64_t TriangleMesh::added_since(uint64_t token) const {
  return token != 0 && token == window_ ? triangles_added_ - window_added_from_ : -1;
}

// Called before the vertices take their new positions: the running sum of each call's largest
// move, and the vertices' paths in the open change window. The largest move comes from the largest
// squared move (sqrt is monotone and correctly rounded: one root gives the value of a root per
// vertex). A vertex's path is the sum of its moves' lengths: each addition rounds by a relative
// 1e-16, far inside the 1% margin the candidate lists keep on the skin.
void TriangleMesh::note_travel(const std::vector<int>& ids, const std::vector<Vec3>& positions) {
  const bool window = window_ != 0;
  if (window && window_path_.size() < vertices_.size()) {
    window_path_.resize(vertices_.size(), 0.0);
    window_stamp_.resize(vertices_.size(), 0);
  }
  double largest_move2 = 0.0, longest = window_travel_m_;
  for (size_t i = 0; i < ids.size(); ++i) {
    const int v = ids[i];
    const double move2 = (positions[i] - vertices_[v]).squaredNorm();
    largest_move2 = std::max(largest_move2, move2);
    if (!window) continue;
    if (window_stamp_[v] != window_) {
      window_stamp_[v] = window_;
      window_path_[v] = 0.0;
    }
    window_path_[v] += std::sqrt(move2);
    longest = std::max(longest, window_path_[v]);
  }
  vertex_travel_m_ += std::sqrt(largest_move2);
  ++vertex_moves_;
  window_travel_m_ = longest;
}

void TriangleMesh::move_vertices(const std::vector<int>& ids, const std::vector<Vec3>& positions,
                                 const std::vector<int>* around) {
  if (ids.size() != positions.size())
    throw std::invalid_argument("triangle mesh: move_vertices: " + std::to_string(ids.size()) + " ids but " +
                                std::to_string(positions.size()) + " positions");
  for (size_t i = 0; i < ids.size(); ++i) {
    if (ids[i] < 0 || ids[i] >= vertex_count())
      throw std::invalid_argument("triangle mesh: move_vertices: no vertex " + std::to_string(ids[i]));
    if (!positions[i].allFinite())
      throw std::invalid_argument("triangle mesh: move_vertices: non-finite position for vertex " +
                                  std::to_string(ids[i]));
  }
  note_travel(ids, positions);
  // The triangles around the moved vertices, each once: the caller's list, or found here with a
  // mark per slot rather than a sort (the order in which they are re-indexed changes nothing that
  // queries return). The buffers are kept between calls: wear moves a few vertices every step.
  if (!around) {
    std::vector<int>& found = move_touched_;
    found.clear();
    if (move_mark_.size() < rec_.size()) move_mark_.resize(rec_.size(), 0);
    for (int v : ids)
      for (int t : incident_[v])
        if (!move_mark_[t]) {
          move_mark_[t] = 1;
          found.push_back(t);
        }
    for (int t : found) move_mark_[t] = 0;
    around = &found;
  }
  // Every vertex and every record first, so that the index's flat-cell bookkeeping sees the final
  // corners of all triangles; then the triangles that moved beyond their slack go from their old
  // corners to their new ones in the index (TriangleGrid::move; wear's nanometre moves usually stay
  // within it). The records of a few triangles ahead are prefetched: they are rarely in cache.
  for (size_t i = 0; i < ids.size(); ++i) vertices_[ids[i]] = positions[i];
  const std::vector<int>& touched = *around;
  const size_t n = touched.size();
  constexpr size_t ahead = 8;
  std::vector<int>& regrid = move_regrid_;
  std::vector<TriangleCorners>& before = move_before_;
  regrid.clear();
  before.clear();
  for (size_t k = 0; k < std::min(n, ahead); ++k) __builtin_prefetch(&rec_[touched[k]]);
  for (size_t k = 0; k < n; ++k) {
    if (k + ahead < n) {
      __builtin_prefetch(&rec_[touched[k + ahead]]);
      __builtin_prefetch(reinterpret_cast<const char*>(&rec_[touched[k + ahead]]) + 64);
    }
    const int t = touched[k];
    Record& rec = rec_[t];
    // The new corners are read once (their vertex ids are in the record: no look-up of the
    // triangle); the old ones are kept only for a triangle the index must move.
    const TriangleCorners now{vertices_[rec.v[0]], vertices_[rec.v[1]], vertices_[rec.v[2]]};
    const double step = TriangleGrid::corner_step(rec.g, now);
    // Corners unchanged (a wear step smaller than the coordinates' rounding, or a triangle of the
    // caller's list whose vertices did not move): neither the record nor the index has anything to
    // update. For a face in an axis plane the index would otherwise re-check its cells' flatness,
    // clipping every triangle there.
    if (step == 0.0) continue;
    drop_flat_patches();
    if (TriangleGrid::may_skip_move(rec.slack, rec.travel, step, now)) {
      ++moves_skipped_;
    } else {
      regrid.push_back(t);
      before.push_back(rec.g);
    }
    set_geometry(rec, now);
  }
  for (size_t k = 0; k < regrid.size(); ++k) {
    grid_.move(regrid[k], before[k], rec_[regrid[k]].g, geometry());
    registered(regrid[k]);
  }
}

double TriangleMesh::extent_about(const Vec3& c) const {
  if (grid_.empty()) return 0.0;
  Vec3 lo, hi;
  grid_.bounds(lo, hi);
  const Vec3 far = (lo - c).cwiseAbs().cwiseMax((hi - c).cwiseAbs());
  return far.norm();
}

Vec3 TriangleMesh::normal(int t) const { return rec_[t].n; }

double TriangleMesh::area(int t) const {
  const TriangleCorners& g = rec_[t].g;
  return 0.5 * cross(g.b - g.a, g.c - g.a).norm();
}

void TriangleMesh::live_triangles(std::vector<Vec3i>& tris, std::vector<int>& ids) const {
  tris.clear();
  ids.clear();
  tris.reserve(live_count_);
  ids.reserve(live_count_);
  for (int t = 0; t < triangle_slots(); ++t)
    if (alive_[t]) {
      tris.push_back(triangles_[t]);
      ids.push_back(t);
    }
}

void TriangleMesh::touches_near(const Vec3& x, double r, std::vector<WallTouch>& out) const {
  // A sphere over a flat, axis-aligned, fully meshed part (a floor, a box wall): the surface inside
  // it is a disk of one plane, so its one contact is the face contact of the triangle holding the
  // projection of the centre, when that projection lies inside it by a margin. The general path
  // below would give exactly this contact: the other triangles of the disk are coplanar, their
  // closest points lie farther by at least the margin (their candidates, if any, join this
  // patch and lose), so it is not evaluated for them.
  const Record* records = rec_.data();
  auto prefetch = [records](int t) {  // both cache lines of the record
    __builtin_prefetch(records + t);
    __builtin_prefetch(reinterpret_cast<const char*>(records + t) + 64);
  };
  int ids[8], nids = 0, axis = -1;
  double plane = 0.0;
  const auto flat = flat_cells_ ? grid_.query_flat(x, r, ids, nids, 8, axis, plane, prefetch)
                                : TriangleGrid::FlatQuery::General;
  switch (flat) {
    case TriangleGrid::FlatQuery::Nothing:
      return;
    case TriangleGrid::FlatQuery::Plane: {
      WallTouch w;
      for (int k = 0; k < nids; ++k) {
        const Record& rec = records[ids[k]];
        if (rec.degenerate) continue;
        const FlatFace f = flat_face(rec, ids[k], x, r, w);
        if (f == FlatFace::Outside) continue;
        if (f == FlatFace::Undecided) break;
        if (f == FlatFace::Touch) out.push_back(w);
        return;
      }
      break;
    }
    case TriangleGrid::FlatQuery::General:
      break;
  }
  touches_general(x, r, out);
}

// Flattened: GCC keeps closest_on_triangle out of line here, and inlining it takes 5 % off the
// shortcut's query (70 to 66 ns in a loop over the peer bed's floor spheres); the same operations,
// so the same bits.
[[gnu::flatten]] TriangleMesh::FlatFace TriangleMesh::flat_face(const Record& rec, int t, const Vec3& x, double r, WallTouch& w) const {
  const TriangleCorners& g = rec.g;
  const ClosestOnTriangle c = closest_on_triangle(x, g.a, g.b, g.c);
  if (c.feature != TriFeature::Face) return FlatFace::Outside;
  // Distance of the projection from each edge line (in-plane, as |edge x (p - corner)| / |edge|).
  const double margin = 1e-6 * r;
  const Vec3 p = c.point;
  const Vec3 e0 = g.b - g.a, e1 = g.c - g.b, e2 = g.a - g.c;
  const double m2 = margin * margin;
  if (e0.cross(p - g.a).squaredNorm() < m2 * e0.squaredNorm() || e1.cross(p - g.b).squaredNorm() < m2 * e1.squaredNorm() ||
      e2.cross(p - g.c).squaredNorm() < m2 * e2.squaredNorm())
    return FlatFace::Undecided;  // near an edge or corner: the general path decides
  // As the general path computes a face contact.
  const double d2 = (x - c.point).squaredNorm();
  if (!(d2 < r * r)) return FlatFace::OutOfReach;  // the nearest point of the plane is out of reach
  const double h = rec.n.dot(x - g.a);
  if (h == 0.0) return FlatFace::Undecided;  // centre in the plane: the general path decides
  w.point = x - h * rec.n;
  w.normal = h > 0.0 ? rec.n : Vec3(-rec.n);
  w.overlap = r - std::abs(h);
  w.feature = t;
  return FlatFace::Touch;
}

TriangleMesh::FlatFace TriangleMesh::patch_face(int t, const Vec3& x, double r, WallTouch& w) const {
  // flat_around's reach: the ball's box in the patch's box means the surface inside the ball is a
  // convex piece of the plane, as when flat_around says so; the rest is flat_face's test.
  const FlatPatch& p = patches_[t];
  const double reach = r + 2.0 * (grid_.pad() + 1e-9 * r);
  bool inside = true;
  for (int a = 0; a < 3; ++a) inside &= (x[a] - reach >= double(p.lo[a])) & (x[a] + reach <= double(p.hi[a]));
  if (!inside) return FlatFace::Undecided;
  const int axis = std::abs(p.n[1]) > 0.5 ? 1 : (std::abs(p.n[2]) > 0.5 ? 2 : 0);
  const double xu = x[(axis + 1) % 3], xv = x[(axis + 2) % 3];
  // The projection inside every edge by flat_face's margin, plus the rounding of the edge
  // distances (a few ulps of the terms), so that the general path classifies it as the face.
  const double margin = 1e-6 * r;
  for (int k = 0; k < 3; ++k) {
    const double* e = p.edge[k];
    const double dist = e[0] * xu + e[1] * xv + e[2];
    if (!(dist >= margin + 1e-15 * (std::abs(xu) + std::abs(xv) + std::abs(e[2])))) return FlatFace::Undecided;
  }
  // As flat_face computes a face contact (n has exact zeros off its axis: the record's n.dot(x - a)).
  const double h = p.n[axis] * (x[axis] - p.plane);
  if (h == 0.0) return FlatFace::Undecided;
  const double ah = std::abs(h);
  // |x - projection|^2 is h^2 to rounding; a height within 1e-9 of r is left to flat_face.
  if (ah > r * (1.0 + 1e-9)) return FlatFace::OutOfReach;
  if (!(ah < r * (1.0 - 1e-9))) return FlatFace::Undecided;
  w.point = x - h * p.n;
  w.normal = h > 0.0 ? p.n : Vec3(-p.n);
  w.overlap = r - ah;
  w.feature = t;
  return FlatFace::Touch;
}

bool TriangleMesh::decided_on_patch(int t, const Vec3& x, double r, std::vector<WallTouch>& out) const {
  WallTouch w;
  const FlatFace f = patch_face(t, x, r, w);
  if (f == FlatFace::Touch) out.push_back(w);
  return f == FlatFace::Touch || f == FlatFace::OutOfReach;
}

bool TriangleMesh::touch_on_patch(const Vec3& x, double r, int64_t previous, std::vector<WallTouch>& out) const {
  if (!patches_ready_ || previous < 0 || previous >= triangle_slots() || !alive_[previous]) return false;
  return decided_on_patch(static_cast<int>(previous), x, r, out);
}

bool TriangleMesh::touch_again(const Vec3& x, double r, int64_t previous, std::vector<WallTouch>& out) const {
  // The search's answer without the search: when the surface the ball reaches is one convex piece
  // of the previous triangle's plane (TriangleGrid::flat_around reads that from one cell's masks),
  // every triangle it touches joins one patch whose deepest point is the projection of x, so a
  // face contact held by the flat path's margin is the one contact. If previous holds the
  // projection so, its face test decides exactly as the flat path's would; if not, the search runs.
  if (previous >= triangle_slots() || !alive_[previous]) return false;
  const int t = static_cast<int>(previous);
  if (patches_ready_ && decided_on_patch(t, x, r, out)) return true;
  const Record& rec = rec_[t];
  if (rec.plane_axis < 0) return false;
  const int axis = rec.plane_axis;
  Vec3 p = x;
  p[axis] = rec.g.a[axis];
  if (!grid_.flat_around(p, axis, x, r)) return false;
  WallTouch w;
  const FlatFace f = flat_face(rec, t, x, r, w);
  if (f == FlatFace::Touch) out.push_back(w);
  return f == FlatFace::Touch || f == FlatFace::OutOfReach;
}

void TriangleMesh::touches_general(const Vec3& x, double r, std::vector<WallTouch>& out) const {
  const double r2 = r * r;
  SmallVec<Hit, 16> hits;
  const Record* records = rec_.data();
  auto prefetch = [records](int t) {  // both cache lines of the record
    __builtin_prefetch(records + t);
    __builtin_prefetch(reinterpret_cast<const char*>(records + t) + 64);
  };
  grid_.query(x, r, prefetch, [&](int t) {
    const Record& rec = records[t];
    if (rec.degenerate) return;
    const TriangleCorners& g = rec.g;
    const ClosestOnTriangle c = closest_on_triangle(x, g.a, g.b, g.c);
    const double d2 = (x - c.point).squaredNorm();
    if (!(d2 < r2)) return;
    const double h = rec.n.dot(x - g.a);  // signed height above the triangle's plane
    Hit hit;
    hit.tri = t;
    hit.feature = c.feature;
    for (int k = 0; k < 3; ++k) hit.v[k] = rec.v[k];
    if (c.feature == TriFeature::Face) {
      // Project onto the plane: the normal is exactly the face normal and the distance exactly the
      // plane distance, as for an analytic plane.
      hit.point = x - h * rec.n;
      hit.dist = std::abs(h);
    } else {
      hit.point = c.point;
      hit.dist = std::sqrt(d2);
    }
    hit.side = h > 0.0 ? rec.n : (h < 0.0 ? Vec3(-rec.n) : Vec3::Zero());
    hits.push_back(hit);
  });
  if (hits.empty()) return;
  auto emit = [&](const Vec3& point, const Vec3& normal, double overlap, int feature) {
    WallTouch w;
    w.point = point;
    w.normal = normal;
    w.overlap = overlap;
    w.feature = feature;
    out.push_back(w);
  };
  if (hits.size() == 1) {
    // One triangle within reach: its closest point is the only minimum (its neighbours on a shared
    // edge or corner would contain that point and be within reach too).
    const Hit& h = hits[0];
    if (h.feature == TriFeature::Face) {
      if (!h.side.isZero()) emit(h.point, h.side, r - h.dist, h.tri);
    } else if (h.dist > 0.0) {
      emit(h.point, (x - h.point) / h.dist, r - h.dist, h.tri);
    }
    return;
  }
  // The hits come in grid order; nothing below depends on it except the order of several touches,
  // which is sorted at the end.
  const int nh = hits.size();
  // Two closest points closer than this are the same point (rounding at shared edges and corners).
  const double eps = 1e-9 * r + 1e-12 * x.cwiseAbs().maxCoeff();
  const double eps2 = eps * eps;

  // Every triangle containing a point within reach is itself within reach, so the triangles around
  // an edge or a corner hit are all among the hits: the minimum tests need nothing else.
  SmallVec<Candidate, 8> cands;
  DisjointSets sets(nh);
  for (int i = 0; i < nh; ++i) {
    const Hit& hi = hits[i];
    Candidate c;
    c.hit = i;
    c.point = hi.point;
    c.overlap = r - hi.dist;
    c.min_tri = hi.tri;
    if (hi.feature == TriFeature::Face) {
      c.kind = 0;
      c.normal = hi.side;
      if (c.normal.isZero()) continue;  // centre in the plane: only possible for overlap = r
      cands.push_back(c);
      continue;
    }
    const int k = feature_index(hi.feature);
    const bool edge = is_edge(hi.feature);
    const int va = hi.v[k], vb = edge ? hi.v[(k + 1) % 3] : -1;
    c.kind = edge ? 1 : 2;
    bool ok = true;
    for (int j = 0; j < nh && ok; ++j) {
      if (j == i || !has_vertex(hits[j].v, va) || (edge && !has_vertex(hits[j].v, vb))) continue;
      ok = (hits[j].point - hi.point).squaredNorm() <= eps2;
    }
    if (!ok || !(hi.dist > 0.0)) continue;
    for (int j = 0; j < nh; ++j) {
      if (j == i || !has_vertex(hits[j].v, va) || (edge && !has_vertex(hits[j].v, vb))) continue;
      sets.join(i, j);
      c.min_tri = std::min(c.min_tri, hits[j].tri);
    }
    c.normal = (x - hi.point) / hi.dist;
    cands.push_back(c);
  }
  if (cands.empty()) return;
  if (cands.size() == 1) {
    emit(cands[0].point, cands[0].normal, cands[0].overlap, cands[0].min_tri);
    return;
  }
  // Several minima: join those on one smooth patch (touched triangles sharing a corner whose
  // sphere-facing normals differ by less than the patch angle), keep the deepest of each.
  for (int i = 0; i < nh; ++i) {
    if (hits[i].side.isZero()) continue;
    for (int j = i + 1; j < nh; ++j) {
      if (hits[j].side.isZero() || sets.root(i) == sets.root(j)) continue;
      if (hits[i].side.dot(hits[j].side) >= patch_cos_ && shares_vertex(hits[i].v, hits[j].v)) sets.join(i, j);
    }
  }
  auto better = [&](const Candidate& a, const Candidate& b) {  // a total order: ties never
    if (a.overlap != b.overlap) return a.overlap > b.overlap;   // depend on the grid's order
    if (a.kind != b.kind) return a.kind < b.kind;
    if (a.min_tri != b.min_tri) return a.min_tri < b.min_tri;
    return hits[a.hit].tri < hits[b.hit].tri;
  };
  // Patches in the order of the smallest triangle that holds one of their minima (independent of
  // the grid's order; the Simulation matches contact histories in this order).
  struct Patch {
    int key, winner;
  };
  SmallVec<Patch, 8> patches;
  for (int a = 0; a < cands.size(); ++a) {
    const int ra = sets.root(cands[a].hit);
    bool first = true;
    Patch pt{hits[cands[a].hit].tri, a};
    for (int b = 0; b < cands.size() && first; ++b) {
      if (sets.root(cands[b].hit) != ra) continue;
      if (b < a) first = false;  // this patch was gathered with its first candidate
      else {
        pt.key = std::min(pt.key, hits[cands[b].hit].tri);
        if (better(cands[b], cands[pt.winner])) pt.winner = b;
      }
    }
    if (first) patches.push_back(pt);
  }
  std::sort(patches.begin(), patches.end(), [](const Patch& a, const Patch& b) { return a.key < b.key; });
  for (const Patch& pt : patches) {
    const Candidate& w = cands[pt.winner];
    emit(w.point, w.normal, w.overlap, w.min_tri);
  }
}

void TriangleMesh::save_state(StateWriter& w) const {
  w.tag("triangle_mesh");
  w.put_vector(vertices_);
  w.put_vector(triangles_);
  w.put_vector(alive_);
  w.put_vector(free_slots_);
  w.put(grid_.cell_size());
  w.put(patch_angle_);
}

void TriangleMesh::load_state(StateReader& r) {
  r.expect_tag("triangle_mesh");
  std::vector<Vec3> vertices;
  std::vector<Vec3i> triangles;
  std::vector<uint8_t> alive;
  std::vector<int> free_slots;
  r.get_vector(vertices);
  r.get_vector(triangles);
  r.get_vector(alive);
  r.get_vector(free_slots);
  const double h = r.get<double>();
  const double angle = r.get<double>();
  if (alive.size() != triangles.size()) throw std::runtime_error("checkpoint is corrupt: triangle mesh flags");
  vertices_ = std::move(vertices);
  window_ = 0;   // the vertices jumped: a window open before the load no longer bounds them
  triangles_ = std::move(triangles);
  alive_ = std::move(alive);
  free_slots_ = std::move(free_slots);
  set_patch_angle(angle);
  const size_t n = triangles_.size();
  rec_.assign(n, Record{});
  incident_.assign(vertices_.size(), {});
  live_count_ = 0;
  for (size_t t = 0; t < n; ++t) {
    if (!alive_[t]) continue;
    check_triangle(triangles_[t], "checkpoint triangle");
    update_geometry(static_cast<int>(t));
    for (int k = 0; k < 3; ++k) incident_[triangles_[t][k]].push_back(static_cast<int>(t));
    ++live_count_;
  }
  // Query results do not depend on the grid's origin or insertion order, so rebuilding it with the
  // saved cell size continues a run exactly.
  index_all(h);
}

}  // namespace tw
