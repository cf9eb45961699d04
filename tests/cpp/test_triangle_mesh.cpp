// Triangle-mesh geometry: closest points, triangle-box overlap, the grid index against brute force,
// one contact per patch (flat planes, edges, corners, creases), local updates against freshly
// built meshes, checkpoints.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <set>

#include "core/triangle_geometry.h"
#include "core/triangle_mesh.h"
#include "mesh_test_util.h"

using namespace tw;
using twtest::Arrays;
using twtest::flat_square;

namespace {

std::vector<WallTouch> query(const TriangleMesh& m, const Vec3& x, double r) {
  std::vector<WallTouch> out;
  m.touches(x, r, out);
  return out;
}

// touches() told the triangle of the last step's contact (previous) gives `expected`, the contacts
// of touches() without it, bit for bit. Returns whether that triangle decided (the shortcut ran).
bool expect_same_after(const TriangleMesh& m, const Vec3& x, double r, int64_t previous,
                       const std::vector<WallTouch>& expected) {
  std::vector<WallTouch> out;
  m.touches(x, r, previous, out);
  EXPECT_EQ(out.size(), expected.size()) << "x = " << x.transpose() << " r = " << r << " previous " << previous;
  for (size_t k = 0; k < std::min(out.size(), expected.size()); ++k) {
    EXPECT_EQ(out[k].point, expected[k].point);
    EXPECT_EQ(out[k].normal, expected[k].normal);
    EXPECT_EQ(out[k].overlap, expected[k].overlap);
    EXPECT_EQ(out[k].feature, expected[k].feature);
  }
  std::vector<WallTouch> ignored;
  return r > 0.0 && m.grid().reaches(x, r) && m.touch_again(x, r, previous, ignored);
}

// Distance from x to the triangle by brute force over the exact closest points of its three
// edges and its plane (independent of the Voronoi-region code under test).
double brute_distance(const Vec3& x, const Vec3& a, const Vec3& b, const Vec3& c) {
  auto seg = [&](const Vec3& p, const Vec3& q) {
    const Vec3 d = q - p;
    const double s = std::clamp((x - p).dot(d) / d.squaredNorm(), 0.0, 1.0);
    return (x - (p + s * d)).norm();
  };
  double best = std::min({seg(a, b), seg(b, c), seg(c, a)});
  const Vec3 n = (b - a).cross(c - a).normalized();
  const Vec3 p = x - n * n.dot(x - a);
  // Inside test by signed areas.
  const double s0 = (b - a).cross(p - a).dot(n), s1 = (c - b).cross(p - b).dot(n), s2 = (a - c).cross(p - c).dot(n);
  if (s0 >= 0 && s1 >= 0 && s2 >= 0) best = std::min(best, std::abs(n.dot(x - a)));
  return best;
}

Arrays random_soup(int n, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0), s(-1.0, 1.0);
  Arrays m;
  for (int i = 0; i < n; ++i) {
    const double size = std::pow(10.0, -2.5 + 2.2 * u(rng));  // 0.003 .. 0.5 m
    const Vec3 c(u(rng), u(rng), u(rng));
    for (int k = 0; k < 3; ++k) m.v.push_back(c + size * Vec3(s(rng), s(rng), s(rng)));
    m.t.emplace_back(3 * i, 3 * i + 1, 3 * i + 2);
  }
  return m;
}

// A unit cube [0,1]^3, each face split into n x n cells of two triangles, normals outward, one
// connected surface (shared edge vertices).
Arrays cube(int n) {
  Arrays out;
  const auto face = [n](auto f) { return twtest::mapped(flat_square(n, 1.0), f); };
  const std::pair<Arrays, Vec3> faces[6] = {
      {face([](Vec3 p) { return Vec3(p.x(), p.y(), 1.0); }), Vec3(0, 0, 1)},
      {face([](Vec3 p) { return Vec3(p.x(), p.y(), 0.0); }), Vec3(0, 0, -1)},
      {face([](Vec3 p) { return Vec3(p.x(), 0.0, p.y()); }), Vec3(0, -1, 0)},
      {face([](Vec3 p) { return Vec3(p.x(), 1.0, p.y()); }), Vec3(0, 1, 0)},
      {face([](Vec3 p) { return Vec3(0.0, p.x(), p.y()); }), Vec3(-1, 0, 0)},
      {face([](Vec3 p) { return Vec3(1.0, p.x(), p.y()); }), Vec3(1, 0, 0)}};
  for (const auto& [g, outward] : faces) {
    const size_t first = out.t.size();
    twtest::append(out, g);
    twtest::orient_along(out, first, outward);
  }
  twtest::merge_close(out);
  return out;
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// kernels

// The closest point p of a convex set to x is characterised by (x - p).(q - p) <= 0 for every q
// of the set (projection theorem); for a triangle the corners suffice. Checked with rounding
// tolerance 1e-12 (coordinates of order 1), plus the feature: a face point strictly inside, an
// edge point on its edge, a corner exactly the corner. The distance also matches brute force.
TEST(TriangleKernels, ClosestPointIsTheProjection) {
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  int seen[7] = {0};
  for (int trial = 0; trial < 20000; ++trial) {
    const Vec3 a(u(rng), u(rng), u(rng)), b(u(rng), u(rng), u(rng)), c(u(rng), u(rng), u(rng));
    if ((b - a).cross(c - a).norm() < 1e-3) continue;
    const Vec3 x = 1.5 * Vec3(u(rng), u(rng), u(rng));
    const ClosestOnTriangle cp = closest_on_triangle(x, a, b, c);
    const Vec3& p = cp.point;
    for (const Vec3& q : {a, b, c}) EXPECT_LE((x - p).dot(q - p), 1e-12);
    EXPECT_NEAR((x - p).norm(), brute_distance(x, a, b, c), 1e-12);
    ++seen[int(cp.feature)];
    const Vec3 corner[3] = {a, b, c};
    if (is_vertex(cp.feature)) {
      EXPECT_EQ(p, corner[feature_index(cp.feature)]);
    } else if (is_edge(cp.feature)) {
      const int k = feature_index(cp.feature);
      const Vec3 e0 = corner[k], e1 = corner[(k + 1) % 3];
      EXPECT_NEAR((p - e0).cross(e1 - e0).norm(), 0.0, 1e-12);
    } else {
      const Vec3 n = (b - a).cross(c - a);
      EXPECT_GT((b - a).cross(p - a).dot(n), 0.0);
      EXPECT_GT((c - b).cross(p - b).dot(n), 0.0);
      EXPECT_GT((a - c).cross(p - c).dot(n), 0.0);
    }
  }
  for (int f = 0; f < 7; ++f) EXPECT_GT(seen[f], 100) << "feature " << f << " never exercised";
}

// Where a sampled point of the triangle lies inside the box, the test must report an overlap;
// where it reports one, some sampled point must lie within one sample spacing of the box.
TEST(TriangleKernels, TriangleBoxOverlapAgreesWithSampling) {
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(-1.0, 1.0), w(0.05, 0.6);
  int yes = 0, no = 0;
  for (int trial = 0; trial < 3000; ++trial) {
    const Vec3 a(u(rng), u(rng), u(rng)), b(u(rng), u(rng), u(rng)), c(u(rng), u(rng), u(rng));
    const Vec3 centre = 0.5 * Vec3(u(rng), u(rng), u(rng));
    const Vec3 half(w(rng), w(rng), w(rng));
    const Vec3 lo = centre - half, hi = centre + half;
    const bool overlap = triangle_box_overlap(a, b, c, lo, hi);
    const int N = 60;
    double nearest = 1e300;
    bool inside = false;
    for (int i = 0; i <= N; ++i)
      for (int j = 0; i + j <= N; ++j) {
        const Vec3 p = a + (b - a) * (double(i) / N) + (c - a) * (double(j) / N);
        const double d2 = box_distance2(p, lo, hi);
        nearest = std::min(nearest, d2);
        inside |= d2 == 0.0;
      }
    const double spacing = std::max({(b - a).norm(), (c - a).norm()}) / N;
    if (inside) {
      EXPECT_TRUE(overlap);
    }
    if (overlap) {
      EXPECT_LE(std::sqrt(nearest), spacing);
    }
    (overlap ? yes : no)++;
  }
  EXPECT_GT(yes, 300);
  EXPECT_GT(no, 300);
}

// ---------------------------------------------------------------------------------------------
// the grid index

// Every triangle within reach of a ball is visited, for balls from far below the cell size to far
// above it: on a soup of triangles spanning two decades of size (hashed cells), the same with a
// second cluster far away, and on a bumpy floor (its cells fill their box: stored densely).
// Balls away from everything visit nothing.
TEST(TriangleGrid, QueriesReturnEveryTriangleWithinReach) {
  for (int variant = 0; variant < 3; ++variant) {
    Arrays m = variant < 2 ? random_soup(3000, 11) : flat_square(40, 1.0, 0, 0, 0.3, true, 0.3, 5);
    if (variant == 1)
      twtest::append(m, twtest::mapped(random_soup(50, 13), [](Vec3 p) { return Vec3(p + Vec3(30, 30, 30)); }));
    if (variant == 2)
      for (Vec3& x : m.v) x.z() += 0.004 * std::sin(7 * x.x()) * std::cos(5 * x.y());
    TriangleMesh mesh(m.v, m.t);
    const TriangleGrid& grid = mesh.grid();
    EXPECT_GT(grid.levels(), 2);
    EXPECT_EQ(grid.dense(), variant == 2);
    std::mt19937_64 rng(12);
    std::uniform_real_distribution<double> u(-0.3, 1.3), lr(-4.0, 0.0);
    for (int q = 0; q < 1500; ++q) {
      const Vec3 x(u(rng), u(rng), u(rng));
      const double r = std::pow(10.0, lr(rng));
      std::set<int> visited;
      grid.query(x, r, [&](int t) { EXPECT_TRUE(visited.insert(t).second) << "visited twice"; });
      ASSERT_EQ(grid.any_within(x, r), !visited.empty()) << "r = " << r;  // the early-exit answer
      for (int t = 0; t < mesh.triangle_slots(); ++t) {
        const Vec3i& tri = mesh.triangle(t);
        if (brute_distance(x, mesh.vertex(tri[0]), mesh.vertex(tri[1]), mesh.vertex(tri[2])) < r) {
          EXPECT_TRUE(visited.count(t)) << "triangle " << t << " missed for r = " << r;
        }
      }
    }
    int visits = 0;
    grid.query(Vec3(5, 5, 5), 0.5, [&](int) { ++visits; });
    EXPECT_EQ(visits, 0);
  }
}

// After triangles are removed, vertices moved and triangles added beyond the box the index was
// built for (outside its dense part), queries still find everything within reach and never return
// a removed triangle; the cells of removed triangles are gone.
TEST(TriangleGrid, LocalUpdatesKeepQueriesComplete) {
  Arrays m = flat_square(30, 1.0, 0, 0, 0, true, 0.3, 21);
  for (Vec3& x : m.v) x.z() += 0.005 * std::sin(9 * x.x() + 2 * x.y());
  TriangleMesh mesh(m.v, m.t);
  ASSERT_TRUE(mesh.grid().dense());
  const size_t cells_before = mesh.grid().cell_count(0);
  const int n0 = mesh.triangle_slots();
  std::mt19937_64 rng(22);
  std::uniform_real_distribution<double> u(0.0, 1.0), s(-0.05, 0.05);
  for (int t = 0; t < n0 / 2; ++t) mesh.remove_triangle(t);  // the half y < 0.5
  EXPECT_LT(mesh.grid().cell_count(0), cells_before);
  for (int k = 0; k < 400; ++k) {
    const int v = static_cast<int>(u(rng) * mesh.vertex_count()) % mesh.vertex_count();
    mesh.move_vertex(v, mesh.vertex(v) + Vec3(s(rng), s(rng), s(rng)));
  }
  for (int k = 0; k < 300; ++k) {
    const Vec3 c(1.0 + 1.5 * u(rng), 1.0 + 1.5 * u(rng), -0.5 + 2.0 * u(rng));
    const int a = mesh.add_vertex(c), b = mesh.add_vertex(c + Vec3(0.02, 0.01, 0)), d = mesh.add_vertex(c + Vec3(0, 0.03, 0.01));
    mesh.add_triangle(Vec3i(a, b, d));
  }
  std::uniform_real_distribution<double> p(-0.2, 2.7), lr(-3.5, -0.5);
  for (int q = 0; q < 1500; ++q) {
    const Vec3 x(p(rng), p(rng), 0.6 * p(rng) - 0.6);
    const double r = std::pow(10.0, lr(rng));
    std::set<int> visited;
    mesh.grid().query(x, r, [&](int t) { visited.insert(t); });
    ASSERT_EQ(mesh.grid().any_within(x, r), !visited.empty()) << "r = " << r;
    for (int t = 0; t < mesh.triangle_slots(); ++t) {
      if (!mesh.alive(t)) {
        EXPECT_FALSE(visited.count(t));
        continue;
      }
      const Vec3i& tri = mesh.triangle(t);
      if (brute_distance(x, mesh.vertex(tri[0]), mesh.vertex(tri[1]), mesh.vertex(tri[2])) < r) {
        EXPECT_TRUE(visited.count(t));
      }
    }
  }
  // Removing everything empties the index.
  for (int t = 0; t < mesh.triangle_slots(); ++t)
    if (mesh.alive(t)) mesh.remove_triangle(t);
  EXPECT_TRUE(mesh.grid().empty());
  EXPECT_EQ(mesh.grid().entry_count(), 0u);
}

// A ball touching a dense floor reaches the few cells under its contact spot, whatever its size:
// the number of triangles visited stays bounded as the radius grows 100-fold (a count, not a time).
TEST(TriangleGrid, TouchingBallVisitsOnlyCellsUnderItsContact) {
  const Arrays floor = flat_square(200, 1.0);  // 80,000 triangles of 5 mm
  TriangleMesh mesh(floor.v, floor.t);
  for (double r : {0.002, 0.02, 0.2}) {
    std::set<int> visited;
    const Vec3 x(0.5123, 0.4871, r - 1e-5);  // overlap 10 um: contact spot radius sqrt(2 r 1e-5)
    mesh.grid().query(x, r, [&](int t) { visited.insert(t); });
    EXPECT_LE(visited.size(), 40u) << "r = " << r;
    EXPECT_EQ(query(mesh, x, r).size(), 1u);
  }
}

// ---------------------------------------------------------------------------------------------
// one contact per patch

// On a flat tessellated square, every sphere gets exactly one contact whose normal, overlap and
// point equal those of the analytic plane (to 1e-15 m: the face case projects onto the plane; at
// edges and corners the closest point carries rounding of order 1e-17 m). Spheres from 0.2 to 10
// triangle sizes, with overlaps up to 90% of the radius, from above and below.
TEST(OneContactPerPatch, FlatSquareHasOneContactEverywhere) {
  for (int n : {1, 100}) {
    for (bool alternate : {false, true}) {
      const Arrays sq = flat_square(n, 1.0, -0.5, -0.5, 0.25, alternate, n > 1 ? 0.3 : 0.0, 7);
      TriangleMesh mesh(sq.v, sq.t);
      std::mt19937_64 rng(9);
      std::uniform_real_distribution<double> u(-0.4, 0.4), f(0.1, 0.999), lr(-2.7, -1.0);
      for (int q = 0; q < 4000; ++q) {
        const double r = std::pow(10.0, lr(rng));
        const double side = q % 5 == 0 ? -1.0 : 1.0;
        const Vec3 x(u(rng), u(rng), 0.25 + side * r * f(rng));
        const auto t = query(mesh, x, r);
        ASSERT_EQ(t.size(), 1u) << "n = " << n << " x = " << x.transpose() << " r = " << r;
        EXPECT_NEAR(t[0].normal.z(), side, 1e-15);
        EXPECT_NEAR(t[0].overlap, r - std::abs(x.z() - 0.25), 1e-15);
        EXPECT_NEAR((t[0].point - Vec3(x.x(), x.y(), 0.25)).norm(), 0.0, 1e-15);
      }
    }
  }
}

// The flat-cell shortcut (spheres over the interior of flat, axis-aligned, fully meshed parts)
// gives bit for bit the contacts of the general path, on floors and box walls facing any axis,
// near and away from their rims, at edges and corners of the triangles, across a slot cut into the
// floor; and the floor's interior cells are flat cells (the shortcut is taken).
TEST(OneContactPerPatch, FlatCellShortcutEqualsTheGeneralPath) {
  Arrays m = flat_square(60, 1.0, 0, 0, 0.1, true, 0.3, 4);
  for (int axis : {0, 1}) {  // two more walls, facing x and y
    const size_t first = m.t.size();
    twtest::append(m, twtest::mapped(flat_square(30, 1.0, 0, 0, 0.0, false, 0.2, 5 + axis), [axis](Vec3 p) {
      return axis == 0 ? Vec3(0.95, p.x(), 0.1 + p.y()) : Vec3(p.x(), 0.9, 0.1 + p.y());
    }));
    twtest::orient_along(m, first, axis == 0 ? Vec3(-1, 0, 0) : Vec3(0, -1, 0));
  }
  TriangleMeshOptions on, off;
  off.flat_cells = false;
  TriangleMesh a(m.v, m.t, on), b(m.v, m.t, off);
  const size_t flat_before = a.grid().flat_cell_count();
  EXPECT_GT(flat_before, a.grid().cell_count(0) / 2);
  // A slot in the floor, as wear leaves: its two rims are separate patches for a sphere across it;
  // the cells it crosses are no longer fully meshed, so no longer flat cells.
  for (int t = 0; t < 7200; ++t)
    if (t / 120 == 30 && (t % 120) / 2 > 10 && (t % 120) / 2 < 50) {
      a.remove_triangle(t);
      b.remove_triangle(t);
    }
  EXPECT_LT(a.grid().flat_cell_count(), flat_before);
  std::mt19937_64 rng(8);
  std::uniform_real_distribution<double> u(-0.05, 1.05), z(0.0, 0.2), lr(-2.5, -1.0);
  int touched = 0, two = 0, decided = 0, eligible = 0, decided_large = 0, eligible_large = 0;
  for (int q = 0; q < 40000; ++q) {
    Vec3 x(u(rng), u(rng), z(rng));
    const Vec3i& tri = m.t[q % m.t.size()];
    if (q % 4 == 1) x = m.v[tri[0]] + Vec3(0, 0, 0.004);                  // over vertices
    if (q % 4 == 2) x = 0.5 * (m.v[tri[0]] + m.v[tri[1]]) + Vec3(0, 0, 0.004);  // over edges
    if (q % 4 == 3) x = Vec3(0.2 + 0.6 * u(rng), 0.49 + 0.05 * z(rng), 0.1 + 0.05 * z(rng));  // by the slot
    const double r = std::pow(10.0, lr(rng));
    const auto ta = query(a, x, r), tb = query(b, x, r);
    ASSERT_EQ(ta.size(), tb.size()) << x.transpose() << " r " << r;
    for (size_t k = 0; k < ta.size(); ++k) {
      EXPECT_EQ(ta[k].point, tb[k].point);
      EXPECT_EQ(ta[k].normal, tb[k].normal);
      EXPECT_EQ(ta[k].overlap, tb[k].overlap);
      EXPECT_EQ(ta[k].feature, tb[k].feature);
    }
    touched += !ta.empty();
    two += ta.size() == 2;
    // Told the last step's triangle: this step's own, a neighbour's (a sphere that slid over an
    // edge), any other, or a dead one. The answer must not change; where the triangle still holds
    // the contact over flat cells it decides.
    if (!ta.empty()) {
      // Spheres at random spots, of less than a third of a cell (inside a cell's 3 x 3 x 3 block)
      // or larger than a cell (in a coarser level's block).
      const bool small = q % 4 == 0 && r < a.grid().cell_size() / 3.0;
      const bool large = q % 4 == 0 && r > a.grid().cell_size();
      const bool d = expect_same_after(a, x, r, ta[0].feature, ta);
      eligible += small;
      decided += small && d;
      eligible_large += large;
      decided_large += large && d;
    }
    const int64_t other = (ta.empty() ? q : ta[0].feature + 1 + q % 3) % int64_t(m.t.size());
    expect_same_after(a, x, r, other, ta);
    expect_same_after(a, x, r, q % 7200, ta);
  }
  EXPECT_GT(touched, 5000);
  EXPECT_GT(two, 100);  // spheres reaching across the slot touch both rims
  EXPECT_GT(decided, eligible / 2) << decided << " of " << eligible;
  // Large spheres over this small floor mostly reach its rims, its walls or the slot (about a fifth
  // reach only flat cells).
  EXPECT_GT(decided_large, eligible_large / 10) << decided_large << " of " << eligible_large;
}

// The named spots of the issue: a face centre, an edge midpoint and a vertex, on 2 and on 20,000
// triangles. Exactly one contact, vertical normal, overlap r - z.
TEST(OneContactPerPatch, FaceCentreEdgeAndVertex) {
  for (int n : {1, 100}) {
    const Arrays sq = flat_square(n, 1.0);
    TriangleMesh mesh(sq.v, sq.t);
    const double h = 1.0 / n;
    const int c = n / 2;
    // Triangle (i,j),(i+1,j),(i+1,j+1) of cell (c,c): centroid; diagonal midpoint; corner.
    const Vec3 spots[3] = {Vec3((c + 2.0 / 3) * h, (c + 1.0 / 3) * h, 0), Vec3((c + 0.5) * h, (c + 0.5) * h, 0),
                           Vec3(c * h, c * h, 0)};
    for (const Vec3& s : spots)
      for (double r : {0.3 * h, 5.0 * h}) {
        const auto t = query(mesh, s + Vec3(0, 0, 0.9 * r), r);
        ASSERT_EQ(t.size(), 1u);
        EXPECT_EQ(t[0].normal, Vec3(0, 0, 1));
        EXPECT_NEAR(t[0].overlap, 0.1 * r, 1e-16);
      }
  }
}

// A sphere rolling across a tessellated plane, along a line through vertices and across edges:
// one contact all the way, with constant normal and overlap (no jump at edges), while the
// touched triangle changes.
TEST(OneContactPerPatch, RollingAcrossEdgesIsSmooth) {
  const Arrays sq = flat_square(50, 1.0, 0, 0, 0, true);
  TriangleMesh mesh(sq.v, sq.t);
  const double r = 0.013;
  std::set<int64_t> features;
  for (const Vec3& dir : {Vec3(1, 1, 0), Vec3(1, 0, 0), Vec3(1, 0.37, 0)}) {
    for (int s = 0; s <= 20000; ++s) {
      const Vec3 x = Vec3(0.1, 0.1, 0.8 * r) + dir.normalized() * (0.7 * s / 20000.0);
      const auto t = query(mesh, x, r);
      ASSERT_EQ(t.size(), 1u) << x.transpose();
      EXPECT_NEAR(t[0].normal.z(), 1.0, 1e-15);
      EXPECT_NEAR(t[0].overlap, 0.2 * r, 1e-15);
      features.insert(t[0].feature);
    }
  }
  EXPECT_GT(features.size(), 100u);
}

// Floor z = 0 (x in [0,1]) and wall x = 0 (z in [0,1]), both tessellated: a sphere in the corner
// touches each face once: two contacts, along +z and +x, with each face's own overlap.
TEST(OneContactPerPatch, ConcaveRightAngleCornerGivesTwo) {
  Arrays m = flat_square(20, 1.0);  // floor z = 0, normal +z
  const size_t first = m.t.size();
  twtest::append(m, twtest::mapped(flat_square(20, 1.0), [](Vec3 p) { return Vec3(p.z(), p.y(), p.x()); }));  // x = 0
  twtest::orient_along(m, first, Vec3(1, 0, 0));  // the wall faces the particles (+x)
  twtest::merge_close(m);                          // one surface, sharing the corner's edge chain
  TriangleMesh mesh(m.v, m.t);
  const double r = 0.05;
  for (double y : {0.5, 0.525, 0.55}) {
    const Vec3 x(r - 0.002, y, r - 0.003);
    auto t = query(mesh, x, r);
    ASSERT_EQ(t.size(), 2u);
    std::sort(t.begin(), t.end(), [](const WallTouch& a, const WallTouch& b) { return a.normal.x() > b.normal.x(); });
    EXPECT_NEAR((t[0].normal - Vec3(1, 0, 0)).norm(), 0.0, 1e-15);
    EXPECT_NEAR(t[0].overlap, 0.002, 1e-15);
    EXPECT_NEAR((t[1].normal - Vec3(0, 0, 1)).norm(), 0.0, 1e-15);
    EXPECT_NEAR(t[1].overlap, 0.003, 1e-15);
  }
}

// On the unit cube (each face 8 x 8 cells): beyond an edge, one contact along the direction from
// the edge to the centre (the edge normal), wherever along the edge (on edge vertices too); beyond
// a corner, one contact along the corner direction; over a face near an edge, one face contact.
TEST(OneContactPerPatch, ConvexEdgeAndCornerGiveOneAlongTheirNormal) {
  const Arrays c = cube(8);
  TriangleMesh mesh(c.v, c.t);
  const double r = 0.05;
  for (double y : {0.5, 0.5 + 1.0 / 16, 0.5 + 1.0 / 32, 0.3141}) {
    const Vec3 off(0.02, 0, 0.03);  // beyond the edge x = 1, z = 1
    const Vec3 x = Vec3(1, y, 1) + off;
    const auto t = query(mesh, x, r);
    ASSERT_EQ(t.size(), 1u) << "y = " << y;
    EXPECT_NEAR((t[0].normal - off.normalized()).norm(), 0.0, 1e-14);
    EXPECT_NEAR(t[0].overlap, r - off.norm(), 1e-15);
    EXPECT_NEAR((t[0].point - Vec3(1, y, 1)).norm(), 0.0, 1e-15);
  }
  const Vec3 off(0.02, 0.025, 0.03);
  auto t = query(mesh, Vec3(1, 1, 1) + off, r);
  ASSERT_EQ(t.size(), 1u);
  EXPECT_NEAR((t[0].normal - off.normalized()).norm(), 0.0, 1e-14);
  EXPECT_NEAR(t[0].overlap, r - off.norm(), 1e-15);
  t = query(mesh, Vec3(0.99, 0.5, 1.04), r);  // over the top face, 1 cm from the edge
  ASSERT_EQ(t.size(), 1u);
  EXPECT_NEAR((t[0].normal - Vec3(0, 0, 1)).norm(), 0.0, 1e-15);
}

// Two tessellated half-planes hinged along y at a dihedral deviation `angle` (concave: the far half
// rises towards the sphere). A shallow concave crease (below the patch angle) is one patch: one
// contact everywhere; a 20 degree concave crease gives two contacts where both faces are closest
// (a band around the bisector) and one elsewhere; a convex crease always gives one.
TEST(OneContactPerPatch, CreasesShallowAndSharp) {
  auto hinge = [](double angle) {
    Arrays left = flat_square(20, 1.0, -1.0, -0.5);  // x in [-1, 0]
    Arrays right = twtest::mapped(flat_square(20, 1.0, 0.0, -0.5), [angle](Vec3 p) {
      return Vec3(p.x() * std::cos(angle), p.y(), p.x() * std::sin(angle));
    });
    twtest::append(left, right);
    twtest::merge_close(left);  // the halves share the hinge's edge chain
    return left;
  };
  const double r = 0.05, z = 0.045;
  auto count_along = [&](const TriangleMesh& mesh, int& twos) {
    twos = 0;
    int ones = 0;
    for (int s = 0; s <= 2000; ++s) {
      const Vec3 x(-0.05 + 0.1 * s / 2000.0, 0.0123, z);
      const size_t n = query(mesh, x, r).size();
      EXPECT_LE(n, 2u);
      (n == 2 ? twos : ones)++;
    }
    return ones;
  };
  int twos = 0;
  {
    const Arrays m = hinge(2.0 * M_PI / 180);
    TriangleMesh mesh(m.v, m.t);
    count_along(mesh, twos);
    EXPECT_EQ(twos, 0);
  }
  {
    const Arrays m = hinge(20.0 * M_PI / 180);
    TriangleMesh mesh(m.v, m.t);
    count_along(mesh, twos);
    EXPECT_GT(twos, 0);
    // Both projections land inside their faces for -z tan(angle) < x < 0 (2D: the left face's
    // projection needs x < 0, the rising face's needs x cos a + z sin a > 0), and both distances
    // are below r there: 0.0164 m of the 0.1 m scanned, some 328 of 2001 positions.
    EXPECT_NEAR(twos, 2001 * z * std::tan(20.0 * M_PI / 180) / 0.1, 3);
  }
  {
    const Arrays m = hinge(-20.0 * M_PI / 180);
    TriangleMesh mesh(m.v, m.t);
    count_along(mesh, twos);
    EXPECT_EQ(twos, 0);
  }
}

// A zero-area triangle (three collinear vertices) in the mesh is skipped without losing contact.
TEST(OneContactPerPatch, DegenerateTriangleIsSkipped) {
  Arrays sq = flat_square(2, 1.0);
  sq.v.emplace_back(0.25, 0.0, 0.0);  // on the edge (0,0)-(0.5,0)
  sq.t.emplace_back(0, 1, static_cast<int>(sq.v.size()) - 1);
  TriangleMesh mesh(sq.v, sq.t);
  const auto t = query(mesh, Vec3(0.25, 0.01, 0.04), 0.05);
  ASSERT_EQ(t.size(), 1u);
  EXPECT_EQ(t[0].normal, Vec3(0, 0, 1));
}

// ---------------------------------------------------------------------------------------------
// local updates and checkpoints

namespace {

// A bumpy surface: a jittered square with some vertices lifted.
Arrays bumpy(uint64_t seed) {
  Arrays m = flat_square(30, 1.0, 0, 0, 0, true, 0.25, seed);
  std::mt19937_64 rng(seed + 1);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  for (Vec3& x : m.v)
    if (u(rng) < 0.3) x.z() += 0.02 * u(rng);
  return m;
}

// Queries of `a` and of a mesh freshly built from a's live triangles (ids compacted in order) give
// bit-identical touches.
void expect_same_as_fresh(const TriangleMesh& a, uint64_t seed) {
  std::vector<Vec3i> tris;
  std::vector<int> ids;
  a.live_triangles(tris, ids);
  const TriangleMesh fresh(a.vertices(), tris);
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-0.1, 1.1), z(-0.05, 0.07), lr(-2.5, -0.8);
  int touched = 0;
  for (int q = 0; q < 3000; ++q) {
    const Vec3 x(u(rng), u(rng), z(rng));
    const double r = std::pow(10.0, lr(rng));
    const auto ta = query(a, x, r), tb = query(fresh, x, r);
    ASSERT_EQ(ta.size(), tb.size());
    for (size_t k = 0; k < ta.size(); ++k) {
      EXPECT_EQ(ta[k].point, tb[k].point);
      EXPECT_EQ(ta[k].normal, tb[k].normal);
      EXPECT_EQ(ta[k].overlap, tb[k].overlap);
      EXPECT_EQ(ta[k].feature, ids[tb[k].feature]);
    }
    touched += !ta.empty();
  }
  EXPECT_GT(touched, 500);
}

}  // namespace

TEST(LocalUpdates, AddRemoveMoveMatchAFreshMesh) {
  const Arrays m = bumpy(31);
  TriangleMesh mesh(m.v, m.t);
  std::mt19937_64 rng(32);
  std::uniform_int_distribution<int> pick(0, mesh.triangle_slots() - 1);
  std::uniform_real_distribution<double> s(-0.01, 0.01), u(0.0, 1.0);
  std::vector<Vec3i> removed;
  for (int k = 0; k < 300; ++k) {
    const int t = pick(rng);
    if (!mesh.alive(t)) continue;
    removed.push_back(mesh.triangle(t));
    mesh.remove_triangle(t);
  }
  expect_same_as_fresh(mesh, 1);
  // Put half back (reusing freed ids), and add new triangles over new vertices.
  for (size_t k = 0; k < removed.size() / 2; ++k) mesh.add_triangle(removed[k]);
  for (int k = 0; k < 50; ++k) {
    const Vec3 c(u(rng), u(rng), 0.03 + 0.02 * u(rng));
    const int a = mesh.add_vertex(c), b = mesh.add_vertex(c + Vec3(0.03, 0, 0.005)),
              d = mesh.add_vertex(c + Vec3(0, 0.04, -0.004));
    mesh.add_triangle(Vec3i(a, b, d));
  }
  expect_same_as_fresh(mesh, 2);
  // Move vertices one by one and in batches.
  for (int k = 0; k < 200; ++k) {
    const int v = static_cast<int>(u(rng) * mesh.vertex_count()) % mesh.vertex_count();
    mesh.move_vertex(v, mesh.vertex(v) + Vec3(s(rng), s(rng), s(rng)));
  }
  std::vector<int> ids;
  std::vector<Vec3> to;
  for (int v = 0; v < mesh.vertex_count(); v += 3) {
    ids.push_back(v);
    to.push_back(mesh.vertex(v) + Vec3(0, 0, 0.003));
  }
  mesh.move_vertices(ids, to);
  expect_same_as_fresh(mesh, 3);
}

TEST(LocalUpdates, BadIndicesAreRejectedWithTheirName) {
  const Arrays sq = flat_square(1, 1.0);
  TriangleMesh mesh(sq.v, sq.t);
  try {
    mesh.add_triangle(Vec3i(0, 1, 9));
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("vertex 9"), std::string::npos) << e.what();
  }
  EXPECT_THROW(mesh.add_triangle(Vec3i(0, 0, 1)), std::invalid_argument);
  EXPECT_THROW(mesh.remove_triangle(7), std::invalid_argument);
  mesh.remove_triangle(1);
  EXPECT_THROW(mesh.remove_triangle(1), std::invalid_argument);
  EXPECT_THROW(TriangleMesh(sq.v, {Vec3i(0, 1, 4)}), std::invalid_argument);
}

// A checkpointed mesh continues exactly: same touches bit for bit, same id reuse afterwards.
TEST(LocalUpdates, SaveAndLoadAreExact) {
  const Arrays m = bumpy(41);
  TriangleMesh a(m.v, m.t);
  for (int t = 0; t < 200; t += 3) a.remove_triangle(t);
  a.move_vertex(17, a.vertex(17) + Vec3(0.001, 0.002, 0.003));
  StateWriter w;
  a.save_state(w);
  TriangleMesh b;
  StateReader r(w.data().data(), w.data().size());
  b.load_state(r);
  EXPECT_TRUE(r.at_end());
  std::mt19937_64 rng(42);
  std::uniform_real_distribution<double> u(0.0, 1.0), z(-0.04, 0.06);
  for (int q = 0; q < 2000; ++q) {
    const Vec3 x(u(rng), u(rng), z(rng));
    const auto ta = query(a, x, 0.03), tb = query(b, x, 0.03);
    ASSERT_EQ(ta.size(), tb.size());
    for (size_t k = 0; k < ta.size(); ++k) {
      EXPECT_EQ(ta[k].point, tb[k].point);
      EXPECT_EQ(ta[k].normal, tb[k].normal);
      EXPECT_EQ(ta[k].overlap, tb[k].overlap);
      EXPECT_EQ(ta[k].feature, tb[k].feature);
    }
  }
  EXPECT_EQ(a.add_triangle(Vec3i(0, 1, 2)), b.add_triangle(Vec3i(0, 1, 2)));
}

// ---------------------------------------------------------------------------------------------
// vertex moves updated in place

namespace {

// The corners of every triangle slot, as the index's bookkeeping reads them (for TriangleGrid::audit).
struct Corners {
  std::vector<TriangleCorners> g;
  std::vector<uint8_t> live;
  explicit Corners(const TriangleMesh& m) {
    for (int t = 0; t < m.triangle_slots(); ++t) {
      const Vec3i& tri = m.triangle(t);
      g.push_back({m.vertex(tri[0]), m.vertex(tri[1]), m.vertex(tri[2])});
      live.push_back(m.alive(t) ? 1 : 0);
    }
  }
  TriangleGrid::Geometry geometry() const {
    return {this, [](const void* self, int t) -> const TriangleCorners& {
              return static_cast<const Corners*>(self)->g[t];
            }};
  }
};

std::string audit(const TriangleMesh& m) {
  const Corners c(m);
  return m.grid().audit(c.geometry(), c.live);
}

// Contacts of `a` equal bit for bit those of a mesh freshly built from its arrays, with and without
// the flat-cell shortcut; the index's queries return every triangle within reach (brute force).
// Spheres over the floor (z = 0.1 before the moves), over the moved vertices and by the wall (x =
// 0.95). Returns the number of spheres that touched.
int expect_contacts_as_fresh(const TriangleMesh& a, const std::vector<int>& moved, uint64_t seed) {
  std::vector<Vec3i> tris;
  std::vector<int> ids;  // fresh id -> a's id
  a.live_triangles(tris, ids);
  TriangleMeshOptions general;
  general.flat_cells = false;
  const TriangleMesh fresh(a.vertices(), tris), fresh_general(a.vertices(), tris, general);
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-0.05, 1.05), f(0.05, 0.999), lr(-2.5, -1.2);
  int touched = 0;
  for (int q = 0; q < 4000; ++q) {
    const double r = std::pow(10.0, lr(rng));
    const double depth = r * f(rng);
    Vec3 x;
    switch (q % 3) {
      case 0: x = Vec3(u(rng), u(rng), 0.1 + (q % 7 == 0 ? -depth : depth)); break;
      case 1: x = a.vertex(moved[q % moved.size()]) + Vec3(0.3 * r * f(rng), -0.2 * r * f(rng), depth); break;
      default: x = Vec3(0.95 - depth, u(rng), 0.1 + 0.5 * f(rng)); break;
    }
    const auto ta = query(a, x, r), tb = query(fresh, x, r), tc = query(fresh_general, x, r);
    EXPECT_EQ(ta.size(), tb.size()) << "x = " << x.transpose() << " r = " << r;
    EXPECT_EQ(ta.size(), tc.size()) << "x = " << x.transpose() << " r = " << r;
    if (ta.size() != tb.size() || ta.size() != tc.size()) return touched;
    for (size_t k = 0; k < ta.size(); ++k) {
      for (const auto* t : {&tb[k], &tc[k]}) {
        EXPECT_EQ(ta[k].point, t->point);
        EXPECT_EQ(ta[k].normal, t->normal);
        EXPECT_EQ(ta[k].overlap, t->overlap);
        EXPECT_EQ(ta[k].feature, ids[t->feature]);
      }
    }
    touched += !ta.empty();
    // The shortcut from the last step's triangle reads the flat cells' hoods, kept through the edits.
    if (!ta.empty()) expect_same_after(a, x, r, ta[0].feature, ta);
    if (q % 4 == 0) {  // the superset property of the in-place boxes
      std::set<int> visited;
      a.grid().query(x, r, [&](int t) { visited.insert(t); });
      for (int t = 0; t < a.triangle_slots(); ++t) {
        const Vec3i& tri = a.triangle(t);
        if (a.alive(t) && brute_distance(x, a.vertex(tri[0]), a.vertex(tri[1]), a.vertex(tri[2])) < r) {
          EXPECT_TRUE(visited.count(t)) << "triangle " << t << " missed for x = " << x.transpose() << " r = " << r;
        }
      }
    }
  }
  return touched;
}

}  // namespace

// The shortcut from the last step's triangle at a floor's rims, where the cells are partly covered
// (planar, not flat), and at the inner corner of an L-shaped floor, where rectangles of single
// cells make a surface that is not convex: the contacts of touches() told the triangle equal the
// general path's bit for bit, for an L cut from a full floor (flags kept through the removals) and
// for one built as an L; the shortcut decides at the straight rims. The L's inner corner lies on
// a cell corner in the second floor (cell size chosen for it), so its cells are each covered by a
// rectangle.
TEST(OneContactPerPatch, ShortcutAtRimsAndInnerCornersEqualsTheGeneralPath) {
  const int n = 40;
  Arrays full = flat_square(n, 1.0, 0, 0, 0.0, true);
  auto in_notch = [n](int t) { const int sq = t / 2, i = sq % n, j = sq / n; return i >= n / 2 && j >= n / 2; };
  Arrays l_shape = full;
  l_shape.t.clear();
  for (int t = 0; t < int(full.t.size()); ++t)
    if (!in_notch(t)) l_shape.t.push_back(full.t[t]);
  TriangleMeshOptions general, aligned;
  general.flat_cells = false;
  aligned.cell_size_m = 0.5 / (8.0 - 0.381966);  // a cell corner at (0.5, 0.5): the inner corner
  TriangleMesh cut(full.v, full.t), built(l_shape.v, l_shape.t, aligned), reference(l_shape.v, l_shape.t, general);
  for (int t = 0; t < int(full.t.size()); ++t)
    if (in_notch(t)) cut.remove_triangle(t);
  ASSERT_EQ(audit(cut), "");
  ASSERT_EQ(audit(built), "");
  std::vector<int> cut_id;  // l_shape's triangle -> its id in `cut`
  for (int t = 0; t < int(full.t.size()); ++t)
    if (!in_notch(t)) cut_id.push_back(t);
  std::mt19937_64 rng(21);
  std::uniform_real_distribution<double> u(-0.05, 1.05), f(0.05, 0.95), lr(-2.3, -1.0);
  int touched = 0, decided = 0;
  for (int q = 0; q < 20000; ++q) {
    const double r = std::pow(10.0, lr(rng));
    Vec3 x(u(rng), u(rng), r * f(rng));
    if (q % 3 == 1) x.head<2>() = Vec3(0.5, 0.5, 0.0).head<2>() + 3.0 * r * Vec3(f(rng) - 0.5, f(rng) - 0.5, 0).head<2>();
    if (q % 3 == 2) x[q % 2] = (q % 4 < 2 ? 0.0 : 1.0) + r * (f(rng) - 0.5);  // by an outer rim
    const auto expected = query(reference, x, r);
    touched += !expected.empty();
    if (expected.empty()) continue;
    const auto own = query(built, x, r);
    ASSERT_EQ(own.size(), expected.size());
    decided += expect_same_after(built, x, r, own[0].feature, expected);
    expect_same_after(built, x, r, (own[0].feature + 1) % int64_t(l_shape.t.size()), expected);
    // The cut floor names its triangles by their ids in the full floor.
    std::vector<WallTouch> in_cut = expected;
    for (WallTouch& w : in_cut) w.feature = cut_id[w.feature];
    expect_same_after(cut, x, r, in_cut[0].feature, in_cut);
  }
  EXPECT_GT(touched, 5000);
  EXPECT_GT(decided, touched / 4) << decided << " of " << touched;

  // Two plates with a gap across a row of cell sides: each cell is covered by one rectangle, yet a
  // sphere over the gap touches both plates (two patches), which the shortcut must leave to the
  // search (the covers are not compatible: neither lies in the other's clip).
  Arrays plates = flat_square(10, 0.5, 0, 0, 0.0, true);  // [0, 0.5] x [0, 0.5] and [0, 0.5] x [0.52, 1.02]
  twtest::append(plates, flat_square(10, 0.5, 0, 0.52, 0.0, true));
  TriangleMeshOptions across;
  across.cell_size_m = 0.51 / (8.0 - 0.381966);  // a row of cell sides at y = 0.51, in the gap
  TriangleMesh two(plates.v, plates.t, across), two_reference(plates.v, plates.t, general);
  ASSERT_EQ(audit(two), "");
  int both = 0;
  for (int q = 0; q < 4000; ++q) {
    const double r = 0.012 + 0.03 * f(rng);
    const Vec3 x(0.5 * u(rng), 0.51 + 0.04 * (f(rng) - 0.5), r * f(rng));
    const auto expected = query(two_reference, x, r);
    if (expected.empty()) continue;
    both += expected.size() == 2;
    expect_same_after(two, x, r, expected[0].feature, expected);
    if (expected.size() == 2) expect_same_after(two, x, r, expected[1].feature, expected);
  }
  EXPECT_GT(both, 500);
}

// Flat patches (the shortcut's first half, which reads no cell): on floors with rims, standing
// walls, a slot, a step, a plate floating above, an L and two plates across a gap, every patch box
// holds only triangles of its plane, which cover its section of that plane (brute force over all
// triangles and a lattice of points); touches() told the last step's triangle equals the general
// path bit for bit; the patches decide most contacts away from the rims, gaps and walls; an edit
// drops them and a rebuilt index has them again.
TEST(OneContactPerPatch, FlatPatchesHoldOnlyTheirPlaneAndEqualTheGeneralPath) {
  std::vector<std::pair<const char*, Arrays>> meshes;
  {  // a floor with two standing walls and a slot, as built (not cut: cuts drop the patches)
    Arrays m = flat_square(60, 1.0, 0, 0, 0.1, true, 0.3, 4);
    Arrays slotted = m;
    slotted.t.clear();
    for (int t = 0; t < int(m.t.size()); ++t)
      if (!(t / 120 == 30 && (t % 120) / 2 > 10 && (t % 120) / 2 < 50)) slotted.t.push_back(m.t[t]);
    for (int axis : {0, 1}) {
      const size_t first = slotted.t.size();
      twtest::append(slotted, twtest::mapped(flat_square(30, 1.0, 0, 0, 0.0, false, 0.2, 5 + axis), [axis](Vec3 p) {
        return axis == 0 ? Vec3(0.95, p.x(), 0.1 + p.y()) : Vec3(p.x(), 0.9, 0.1 + p.y());
      }));
      twtest::orient_along(slotted, first, axis == 0 ? Vec3(-1, 0, 0) : Vec3(0, -1, 0));
    }
    meshes.emplace_back("floor, walls and slot", slotted);
  }
  {  // a step: z = 0 for x < 0.5, z = 0.03 beyond, and the riser between them
    Arrays m = flat_square(20, 0.5, 0, 0, 0.0, true);
    twtest::append(m, flat_square(20, 0.5, 0.5, 0, 0.03, true));
    twtest::append(m, twtest::mapped(flat_square(20, 0.5, 0, 0, 0.0), [](Vec3 p) { return Vec3(0.5, p.x(), 0.03 * p.y() / 0.5); }));
    meshes.emplace_back("step", m);
  }
  {  // a plate floating 4 cm above a floor
    Arrays m = flat_square(40, 1.0, 0, 0, 0.0, true, 0.2, 9);
    twtest::append(m, flat_square(6, 0.3, 0.3, 0.3, 0.04, true));
    meshes.emplace_back("floating plate", m);
  }
  {  // two plates across a gap of 2 cm
    Arrays m = flat_square(10, 0.5, 0, 0, 0.0, true);
    twtest::append(m, flat_square(10, 0.5, 0, 0.52, 0.0, true));
    meshes.emplace_back("gap", m);
  }
  {  // an L
    const int n = 40;
    Arrays full = flat_square(n, 1.0, 0, 0, 0.0, true), l_shape = full;
    l_shape.t.clear();
    for (int t = 0; t < int(full.t.size()); ++t) {
      const int sq = t / 2, i = sq % n, j = sq / n;
      if (!(i >= n / 2 && j >= n / 2)) l_shape.t.push_back(full.t[t]);
    }
    meshes.emplace_back("L", l_shape);
  }
  TriangleMeshOptions general;
  general.flat_cells = false;
  std::mt19937_64 rng(33);
  std::uniform_real_distribution<double> u(-0.05, 1.05), f(0.0, 1.0), lr(-2.3, -1.3);
  for (const auto& [name, m] : meshes) {
    SCOPED_TRACE(name);
    TriangleMesh mesh(m.v, m.t), reference(m.v, m.t, general);
    ASSERT_GT(mesh.flat_patch_count(), 0u);
    // Every patch box: only triangles of its plane meet it, and they cover its section of the plane.
    for (int t = 0; t < mesh.triangle_slots(); ++t) {
      Vec3 lo, hi;
      if (!mesh.flat_patch_box(t, lo, hi)) continue;
      const int axis = TriangleGrid::plane_axis_of(mesh.corners(t));
      ASSERT_GE(axis, 0);
      const double plane = mesh.vertex(mesh.triangle(t)[0])[axis];
      ASSERT_TRUE(lo[axis] < plane && plane < hi[axis]);
      std::vector<int> inside;
      for (int s = 0; s < mesh.triangle_slots(); ++s) {
        const TriangleCorners& g = mesh.corners(s);
        if (!triangle_box_overlap(g.a, g.b, g.c, lo, hi)) continue;
        ASSERT_TRUE(g.a[axis] == plane && g.b[axis] == plane && g.c[axis] == plane) << "patch " << t << ", triangle " << s;
        inside.push_back(s);
      }
      const int pu = (axis + 1) % 3, pv = (axis + 2) % 3;
      for (int i = 0; i <= 8; ++i)
        for (int j = 0; j <= 8; ++j) {
          Vec3 p = Vec3::Constant(plane);
          p[pu] = lo[pu] + (hi[pu] - lo[pu]) * i / 8.0;
          p[pv] = lo[pv] + (hi[pv] - lo[pv]) * j / 8.0;
          bool covered = false;
          for (int s : inside) {
            const TriangleCorners& g = mesh.corners(s);
            covered = covered || (p - closest_on_triangle(p, g.a, g.b, g.c).point).norm() < 1e-12;
          }
          ASSERT_TRUE(covered) << "patch " << t << " leaves " << p.transpose() << " bare";
        }
    }
    int touched = 0, decided = 0;
    for (int q = 0; q < 6000; ++q) {
      const double r = std::pow(10.0, lr(rng));
      const int t = int(q % m.t.size());
      const int axis = TriangleGrid::plane_axis_of(mesh.corners(t));
      Vec3 x(u(rng), u(rng), u(rng));
      if (axis >= 0 && q % 2 == 0) {  // resting on a random triangle, from either side
        const TriangleCorners& g = mesh.corners(t);
        const double w0 = f(rng), w1 = (1.0 - w0) * f(rng);
        x = g.a + w0 * (g.b - g.a) + w1 * (g.c - g.a);
        x[axis] += (q % 4 == 0 ? 1.0 : -1.0) * r * (0.3 + 0.8 * f(rng));
      }
      const auto expected = query(reference, x, r);
      if (expected.empty()) continue;
      ++touched;
      std::vector<WallTouch> on;
      decided += mesh.touch_on_patch(x, r, expected[0].feature, on);
      expect_same_after(mesh, x, r, expected[0].feature, expected);
      expect_same_after(mesh, x, r, (expected[0].feature + 1 + q % 5) % int64_t(m.t.size()), expected);
    }
    EXPECT_GT(touched, 1000);
    EXPECT_GT(decided, touched / 4) << decided << " of " << touched;
    // An edit drops the patches (the grid's masks decide alone); a rebuilt index has them again.
    // The thread split's weight of a contact follows: a patch's, then a search's.
    const size_t patches = mesh.flat_patch_count();
    EXPECT_EQ(mesh.contact_cost(), 2 * patches >= size_t(mesh.live_triangle_count()) ? TriangleMesh::kPatchContactCost
                                                                                      : TriangleMesh::kContactCost);
    mesh.move_vertex(0, mesh.vertex(0) + Vec3(0.0, 0.0, 1e-4));
    EXPECT_EQ(mesh.flat_patch_count(), 0u);
    EXPECT_EQ(mesh.contact_cost(), TriangleMesh::kContactCost);
    mesh.move_vertex(0, mesh.vertex(0) - Vec3(0.0, 0.0, 1e-4));
    mesh.rebuild_index();
    EXPECT_EQ(mesh.flat_patch_count(), patches);
  }
}

// Pristine triangles of a flat floor lifted out of the plane and across cells (re-binned): erase
// leaves the flags of the cells they come back to for their insertion to settle, and recomputes the
// others. The audit recomputes every flag from scratch.
TEST(LocalUpdates, TrianglesLeavingFlatCellsClearTheirFlags) {
  Arrays m = flat_square(40, 1.0, 0, 0, 0.1, true, 0.3, 3);
  TriangleMesh mesh(m.v, m.t);
  const double h = mesh.grid().cell_size();
  const size_t flat0 = mesh.grid().flat_cell_count();
  const size_t rebinned0 = mesh.grid().moves_rebinned();
  std::mt19937_64 rng(7);
  std::uniform_int_distribution<int> interior(0, 38);
  for (int k = 0; k < 40; ++k) {
    const int v = (1 + interior(rng)) * 41 + 1 + interior(rng);  // away from the floor's edge
    mesh.move_vertex(v, mesh.vertex(v) + Vec3(0.45 * h, -0.45 * h, 0.05 * h));
    ASSERT_EQ(audit(mesh), "") << "after moving vertex " << v;
  }
  EXPECT_GT(mesh.grid().moves_rebinned(), rebinned0 + 40);
  EXPECT_LT(mesh.grid().flat_cell_count(), flat0);
}

// Wear moves vertices by nanometres every step: a triangle that stays in its cells is updated in
// place (new entry boxes, content boxes grown, never shrunk), one that leaves them is re-binned.
// Either way the index must stay what the queries need: after moves that stay in their cells, moves
// that cross cells, and moves out of and back into a flat plane, the index is consistent (audit:
// every entry where and as insert() puts it, boxes holding their contents, flat flags exact) and the
// contacts equal a fresh mesh's bit for bit, with and without the flat-cell shortcut.
TEST(LocalUpdates, InPlaceMovesMatchAFreshMesh) {
  Arrays m = flat_square(40, 1.0, 0, 0, 0.1, true, 0.3, 3);  // a floor: flat cells
  const size_t first = m.t.size();
  twtest::append(m, twtest::mapped(flat_square(20, 1.0, 0, 0, 0.0, false, 0.2, 4),
                                   [](Vec3 p) { return Vec3(0.95, p.x(), 0.1 + p.y()); }));
  twtest::orient_along(m, first, Vec3(-1, 0, 0));  // a wall facing -x: flat cells along x
  TriangleMesh mesh(m.v, m.t);
  ASSERT_EQ(audit(mesh), "");
  const size_t flat0 = mesh.grid().flat_cell_count();
  ASSERT_GT(flat0, mesh.grid().cell_count(0) / 2);
  const int floor_vertices = 41 * 41;
  std::mt19937_64 rng(51);
  std::uniform_int_distribution<int> floor_vertex(0, floor_vertices - 1), any_vertex(0, mesh.vertex_count() - 1);
  std::uniform_real_distribution<double> s(-1.0, 1.0);
  const double h = mesh.grid().cell_size();

  // 1. Wear-like moves: nanometres along the floor's normal (out of its plane), in batches as the
  // surface wall makes them; some of tens of micrometres (tens of the entry boxes' quanta of 1/65535
  // cell: the boxes change, the cells do not); a few in the plane (the cell may stay flat:
  // recomputed exactly).
  std::vector<int> worn(50);  // a wear scar: the same vertices again and again
  for (int& v : worn) v = floor_vertex(rng);
  std::uniform_int_distribution<int> scar(0, static_cast<int>(worn.size()) - 1);
  std::vector<int> moved;
  for (int batch = 0; batch < 120; ++batch) {
    std::vector<int> ids;
    std::vector<Vec3> to;
    for (int k = 0; k < 4; ++k) {
      const int v = worn[scar(rng)];
      if (std::find(ids.begin(), ids.end(), v) != ids.end()) continue;
      ids.push_back(v);
      const double dz = (batch % 6 == 4 ? -3e-5 : -1e-9) * (1.5 + s(rng));
      const Vec3 d = batch % 6 == 5 ? Vec3(1e-9 * s(rng), 1e-9 * s(rng), 0.0) : Vec3(0, 0, dz);
      to.push_back(mesh.vertex(v) + d);
    }
    mesh.move_vertices(ids, to);
    moved.insert(moved.end(), ids.begin(), ids.end());
  }
  // Most moves change nothing in the index (after the first move of a triangle out of the plane,
  // which writes its boxes in place); the micrometre moves rewrite boxes; almost none cross cells.
  const TriangleGrid& grid = mesh.grid();
  EXPECT_GT(static_cast<size_t>(mesh.moves_skipped()), 1000u);
  EXPECT_GT(grid.moves_in_place(), 200u);
  EXPECT_LT(grid.moves_rebinned(), (static_cast<size_t>(mesh.moves_skipped()) + grid.moves_in_place()) / 50);
  EXPECT_EQ(audit(mesh), "");
  const size_t flat1 = mesh.grid().flat_cell_count();
  EXPECT_LT(flat1, flat0);  // the cells around the lowered vertices are no longer flat
  EXPECT_GT(expect_contacts_as_fresh(mesh, moved, 52), 1000);

  // 2. Moves across cells: up to 0.4 cell sizes in any direction, one by one and batched.
  const size_t rebinned1 = mesh.grid().moves_rebinned();
  for (int k = 0; k < 150; ++k) {
    const int v = any_vertex(rng);
    mesh.move_vertex(v, mesh.vertex(v) + 0.4 * h * Vec3(s(rng), s(rng), 0.2 * s(rng)));
    moved.push_back(v);
  }
  EXPECT_GT(mesh.grid().moves_rebinned(), rebinned1 + 50);
  EXPECT_EQ(audit(mesh), "");
  EXPECT_GT(expect_contacts_as_fresh(mesh, moved, 53), 1000);

  // 3. Everything back to where it was (one batch): the moved triangles re-enter their planes and
  // their cells are flat again, exactly as many as at the start.
  std::vector<int> all(mesh.vertex_count());
  std::vector<Vec3> back;
  for (int v = 0; v < mesh.vertex_count(); ++v) all[v] = v, back.push_back(m.v[v]);
  mesh.move_vertices(all, back);
  EXPECT_EQ(audit(mesh), "");
  EXPECT_EQ(mesh.grid().flat_cell_count(), flat0);
  EXPECT_GT(expect_contacts_as_fresh(mesh, moved, 54), 1000);
}

// A change window bounds every surface point's travel by the longest vertex path since it started
// (not by the sum of each move's largest step, which grows with every call whatever it moves), ends
// when another starts, and does not survive a load (the vertices jump).
TEST(LocalUpdates, ChangeWindowBoundsTravelByTheLongestVertexPath) {
  Arrays m = flat_square(10, 1.0, 0, 0, 0, true, 0.3, 3);
  TriangleMesh mesh(m.v, m.t);
  const int a = 0, b = mesh.vertex_count() - 1;
  EXPECT_EQ(mesh.travel_since(0), std::numeric_limits<double>::infinity());
  const uint64_t w = mesh.start_window();
  EXPECT_EQ(mesh.travel_since(w), 0.0);
  const double sum0 = mesh.vertex_travel_m();
  for (int k = 0; k < 10; ++k) {  // a and b in turn, 1 mm each time, down and up
    const int v = k % 2 ? a : b;
    mesh.move_vertex(v, mesh.vertex(v) + Vec3(0, 0, k % 4 < 2 ? -1e-3 : 1e-3));
  }
  EXPECT_NEAR(mesh.travel_since(w), 5e-3, 1e-15);             // each vertex went 5 mm along its path
  EXPECT_NEAR(mesh.vertex_travel_m() - sum0, 10e-3, 1e-15);   // the running sum counts every call
  mesh.move_vertices({a, b}, {mesh.vertex(a) + Vec3(3e-3, 0, 0), mesh.vertex(b) + Vec3(0, 4e-3, 0)});
  EXPECT_NEAR(mesh.travel_since(w), 9e-3, 1e-15);
  EXPECT_EQ(mesh.added_since(w), 0);
  const int c = mesh.add_vertex(Vec3(2, 2, 0));
  mesh.add_triangle(Vec3i(c, a, b));
  EXPECT_EQ(mesh.added_since(w), 1);
  const uint64_t w2 = mesh.start_window();
  EXPECT_NE(w2, w);
  EXPECT_EQ(mesh.travel_since(w), std::numeric_limits<double>::infinity());  // superseded
  EXPECT_EQ(mesh.added_since(w), -1);
  mesh.move_vertex(a, mesh.vertex(a) + Vec3(0, 0, 2e-3));
  EXPECT_NEAR(mesh.travel_since(w2), 2e-3, 1e-15);   // counts from its own start
  StateWriter out;
  mesh.save_state(out);
  StateReader in(out.data().data(), out.data().size());
  mesh.load_state(in);
  EXPECT_EQ(mesh.travel_since(w2), std::numeric_limits<double>::infinity());
}
