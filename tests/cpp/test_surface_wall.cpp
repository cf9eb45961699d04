// The triangle-surface wear wall (thesis chapter 5, appendix D.2): swept volumes against values
// worked out by hand, the two displacement solvers, and the wall's bookkeeping (barycentric sharing,
// periodic companions, update interval, locality, checkpoints).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <functional>
#include <random>
#include <vector>

#include "tetwall/surface/displacement_solvers.h"
#include "tetwall/surface/surface_wall.h"
#include "tetwall/surface/swept_volume.h"

namespace tw {
namespace {

// ------------------------------------------------------------------------------------------------
// helpers

struct Mesh {
  std::vector<Vec3> x;
  std::vector<Vec3i> t;
};

// nx x ny cells on [0, lx] x [0, ly], z = height(x, y), two triangles per cell, outward +z.
// Vertex (i, j) has index j (nx + 1) + i; cell (i, j) holds triangles 2 (j nx + i) and + 1.
Mesh grid(int nx, int ny, double lx, double ly, const std::function<double(double, double)>& height = nullptr) {
  Mesh m;
  for (int j = 0; j <= ny; ++j)
    for (int i = 0; i <= nx; ++i) {
      const double x = lx * i / nx, y = ly * j / ny;
      m.x.emplace_back(x, y, height ? height(x, y) : 0.0);
    }
  auto id = [&](int i, int j) { return j * (nx + 1) + i; };
  for (int j = 0; j < ny; ++j)
    for (int i = 0; i < nx; ++i) {
      m.t.emplace_back(id(i, j), id(i + 1, j), id(i + 1, j + 1));
      m.t.emplace_back(id(i, j), id(i + 1, j + 1), id(i, j + 1));
    }
  return m;
}

// Reproducible uniform doubles in [0, 1) (mt19937_64 output is fixed by the standard; the
// distribution classes are not, so they are avoided).
struct Rng {
  std::mt19937_64 g;
  explicit Rng(uint64_t seed) : g(seed) {}
  double u() { return static_cast<double>(g() >> 11) * 0x1.0p-53; }
  double u(double a, double b) { return a + (b - a) * u(); }
  Vec3 vec(double a) { return Vec3(u(-a, a), u(-a, a), u(-a, a)); }
};

std::vector<int> all_vertices(size_t n) {
  std::vector<int> v(n);
  for (size_t i = 0; i < n; ++i) v[i] = static_cast<int>(i);
  return v;
}

// The thesis's procedure transcribed as literally as possible (appendix D.2, Listings D.2-D.4):
// recursion, a copy of all vertices updated as the loop goes, every vertex visited, absolute
// volumes, companions summed on the first call only. The reference for the local ThesisSolver.
struct ThesisReference {
  const Mesh& m;
  std::vector<std::vector<int>> triangle_indices;  // per vertex, as the thesis's Vertex stores them
  std::vector<std::pair<int, int>> companions;
  int calls = 0;
  explicit ThesisReference(const Mesh& mesh) : m(mesh), triangle_indices(mesh.x.size()) {
    for (size_t t = 0; t < m.t.size(); ++t)
      for (int k = 0; k < 3; ++k) triangle_indices[m.t[t][k]].push_back(static_cast<int>(t));
  }
  static double get_volume_tetrahedron(const Vec3& a, const Vec3& b, const Vec3& c, const Vec3& d) {
    return std::abs((b - a).cross(c - a).dot(d - a)) / 6.0;
  }
  // Returns the final displacements.
  std::vector<Vec3> move(std::vector<Vec3> displacements, double target, int max_recursive_calls,
                         bool first_call = true) {
    ++calls;
    if (first_call && !companions.empty()) {
      std::vector<Vec3> disps = displacements;
      for (auto& p : companions) {
        displacements[p.first] += disps[p.second];
        displacements[p.second] += disps[p.first];
      }
    }
    std::vector<Vec3> vertices = m.x;  // the copy
    double total_volume = 0.0;
    for (size_t i = 0; i < vertices.size(); i++) {
      for (int p : triangle_indices[i]) {
        const Vec3i& t = m.t[p];
        total_volume += get_volume_tetrahedron(vertices[t[0]], vertices[t[1]], vertices[t[2]],
                                               vertices[i] + displacements[i]);
      }
      vertices[i] += displacements[i];
    }
    const double ratio = target / total_volume;
    if (std::abs(ratio - 1.0) < 1e-6 || max_recursive_calls == 0) return displacements;
    for (auto& d : displacements) d *= ratio;
    return move(displacements, target, max_recursive_calls - 1, false);
  }
};

// ------------------------------------------------------------------------------------------------
// swept volume against hand-computed values

TEST(SweptVolume, SingleMovedVertexOfOneTriangleIsOneTetrahedron) {
  // Right triangle of area 1/2 in z = 0; its corner 0 moved down by h: a tetrahedron of base 1/2 and
  // height h, V = h / 6. Moving it up instead adds material (negative swept volume).
  const Mesh m{{{0, 0, 0}, {1, 0, 0}, {0, 1, 0}}, {{0, 1, 2}}};
  const double h = 0.3;
  std::vector<Vec3> d(3, Vec3::Zero());
  d[0] = Vec3(0, 0, -h);
  EXPECT_NEAR(swept_volume_signed(m.x, m.t, d), h / 6.0, 1e-15);
  EXPECT_NEAR(swept_volume_abs_thesis(m.x, m.t, d), h / 6.0, 1e-15);
  d[0] = Vec3(0.2, -0.1, h);  // tilted upward move: only the normal component counts
  EXPECT_NEAR(swept_volume_signed(m.x, m.t, d), -h / 6.0, 1e-15);
  EXPECT_NEAR(swept_volume_abs_thesis(m.x, m.t, d), h / 6.0, 1e-15);
}

TEST(SweptVolume, CentreVertexOfAFlatFanSweepsAPyramid) {
  // Square [-1, 1]^2 split into four triangles around the centre vertex 4; pushing the centre down
  // by h sweeps a pyramid of base 4 and height h: V = 4 h / 3. An in-plane move sweeps nothing.
  const Mesh m{{{-1, -1, 0}, {1, -1, 0}, {1, 1, 0}, {-1, 1, 0}, {0, 0, 0}},
               {{0, 1, 4}, {1, 2, 4}, {2, 3, 4}, {3, 0, 4}}};
  const double h = 0.25;
  std::vector<Vec3> d(5, Vec3::Zero());
  d[4] = Vec3(0, 0, -h);
  EXPECT_NEAR(swept_volume_signed(m.x, m.t, d), 4.0 * h / 3.0, 1e-15);
  EXPECT_NEAR(swept_volume_abs_thesis(m.x, m.t, d), 4.0 * h / 3.0, 1e-15);
  d[4] = Vec3(0.3, 0.2, 0.0);
  EXPECT_NEAR(swept_volume_signed(m.x, m.t, d), 0.0, 1e-15);
  EXPECT_NEAR(swept_volume_abs_thesis(m.x, m.t, d), 0.0, 1e-15);
}

TEST(SweptVolume, RigidlyTranslatedFlatPatchSweepsAPrism) {
  // A flat 2 m x 1.5 m patch translated by (dx, dy, -h) sweeps an oblique prism: V = A h, whatever
  // the shear (Cavalieri). Every tetrahedron has the same sign, so the thesis's absolute measure
  // agrees. Tolerance: rounding of ~200 tetrahedra of size ~1e-3.
  const Mesh m = grid(7, 5, 2.0, 1.5);
  const double h = 0.04;
  std::vector<Vec3> d(m.x.size(), Vec3(0.03, -0.02, -h));
  EXPECT_NEAR(swept_volume_signed(m.x, m.t, d), 3.0 * h, 1e-14);
  EXPECT_NEAR(swept_volume_abs_thesis(m.x, m.t, d), 3.0 * h, 1e-14);
  // The cubic's coefficients: translation keeps every normal, so V(s) = A h s exactly.
  const SweptCubic c = swept_volume_cubic(m.x, m.t, d);
  EXPECT_NEAR(c.c1, 3.0 * h, 1e-14);
  EXPECT_NEAR(c.c2, 0.0, 1e-14);
  EXPECT_NEAR(c.c3, 0.0, 1e-14);
}

TEST(SweptVolume, RandomInteriorDisplacementsMatchTheEnclosedVolumeChange) {
  // A bumpy patch with random displacements of its interior vertices (boundary fixed): the region
  // between the old and new surface is closed, so its signed volume is the change of the
  // divergence-theorem volume sum_t det(a, b, c) / 6 (an independent formula: no tetrahedra moved
  // one by one). Tolerance: rounding, values are ~1e-2.
  Rng rng(7);
  const Mesh m = grid(6, 6, 1.0, 1.0, [](double x, double y) { return 0.1 * std::sin(3 * x) * std::cos(2 * y); });
  std::vector<Vec3> d(m.x.size(), Vec3::Zero());
  for (int j = 1; j < 6; ++j)
    for (int i = 1; i < 6; ++i) d[j * 7 + i] = rng.vec(0.05);
  auto enclosed = [&](const std::vector<Vec3>& x) {
    double v = 0.0;
    for (const auto& t : m.t) v += x[t[0]].dot(x[t[1]].cross(x[t[2]])) / 6.0;
    return v;
  };
  std::vector<Vec3> moved = m.x;
  for (size_t i = 0; i < moved.size(); ++i) moved[i] += d[i];
  // Moving into the wall (against +z) lowers the volume under the surface: swept = old - new
  // relative to a reference below; the closed-surface formula counts volume on the -z side.
  const double expected = -(enclosed(moved) - enclosed(m.x));
  // Sign check of that formula on a hand case: a pure downward move must give a positive value.
  std::vector<Vec3> down = m.x;
  down[3 * 7 + 3] += Vec3(0, 0, -0.01);
  ASSERT_GT(-(enclosed(down) - enclosed(m.x)), 0.0);
  const double got = swept_volume_signed(m.x, m.t, d);
  EXPECT_NEAR(got, expected, 1e-15 + 1e-12 * std::abs(expected));
  ASSERT_GT(std::abs(expected), 1e-5);  // the case is not trivially zero
  // The cubic in s agrees with summed tetrahedra at several scales (degree 3 is exact).
  const SweptCubic c = swept_volume_cubic(m.x, m.t, d);
  for (double s : {-1.5, 0.5, 1.0, 2.0, 3.7}) {
    std::vector<Vec3> ds = d;
    for (auto& v : ds) v *= s;
    const double direct = swept_volume_signed(m.x, m.t, ds);
    EXPECT_NEAR(c(s), direct, 1e-13 * (c.magnitude(s) + 1e-30)) << "s = " << s;
  }
}

TEST(SweptVolume, SignedVolumeOfARandomFieldIsOrderIndependentInsideTheMesh) {
  // With signed volumes the interior diagonals cancel between neighbours; with the boundary fixed
  // the total cannot depend on the order the vertices move in. Renumbering the vertices in reverse
  // reverses the order; the result must be the same (to rounding).
  Rng rng(11);
  const Mesh m = grid(5, 4, 1.0, 0.8, [](double x, double y) { return 0.05 * x * y; });
  std::vector<Vec3> d(m.x.size(), Vec3::Zero());
  for (int j = 1; j < 4; ++j)
    for (int i = 1; i < 5; ++i) d[j * 6 + i] = rng.vec(0.1);
  const int n = static_cast<int>(m.x.size());
  Mesh r = m;
  std::vector<Vec3> dr(n);
  for (int v = 0; v < n; ++v) r.x[n - 1 - v] = m.x[v], dr[n - 1 - v] = d[v];
  for (auto& t : r.t) t = Vec3i(n - 1 - t[0], n - 1 - t[1], n - 1 - t[2]);
  EXPECT_NEAR(swept_volume_signed(m.x, m.t, d), swept_volume_signed(r.x, r.t, dr), 1e-15);
  // The absolute measure is order dependent in general, which is why the thesis's loop order is kept.
}

TEST(SweptVolume, LocalSubsetsEqualTheWholeMeshAndCountVisits) {
  Rng rng(3);
  const Mesh m = grid(20, 20, 1.0, 1.0);
  std::vector<Vec3> d(m.x.size(), Vec3::Zero());
  const std::vector<int> moved = {50, 51, 72};
  for (int v : moved) d[v] = rng.vec(0.01);
  const VertexTriangles adj = build_vertex_triangles(static_cast<int>(m.x.size()), m.t);
  std::vector<int> tris;
  incident_triangles(adj, moved, tris);
  int64_t visited = 0;
  EXPECT_DOUBLE_EQ(swept_volume_signed(m.x, m.t, d, tris, &visited), swept_volume_signed(m.x, m.t, d));
  EXPECT_EQ(visited, static_cast<int64_t>(tris.size()));
  EXPECT_LE(tris.size(), 18u);  // at most six triangles per grid vertex
  visited = 0;
  // Bit for bit: skipping unmoved vertices only skips exact zeros in the thesis's sum.
  EXPECT_EQ(swept_volume_abs_thesis(m.x, m.t, adj, d, moved, &visited), swept_volume_abs_thesis(m.x, m.t, d));
  EXPECT_LE(visited, 18);
}

TEST(SweptVolume, MarkedIncidentTrianglesEqualTheSortedList) {
  Rng rng(11);
  const Mesh m = grid(12, 9, 1.0, 1.0);
  const VertexTriangles adj = build_vertex_triangles(static_cast<int>(m.x.size()), m.t);
  IdMarks mark;
  mark.reserve_ids(m.t.size());
  std::vector<int> sorted, marked;
  for (int trial = 0; trial < 20; ++trial) {
    std::vector<int> vs;
    for (size_t v = 0; v < m.x.size(); ++v)
      if (rng.u() < 0.1) vs.push_back(static_cast<int>(v));
    incident_triangles(adj, vs, sorted);
    incident_triangles(adj, vs, mark, marked);
    EXPECT_EQ(marked, sorted);
    EXPECT_TRUE(mark.all_clear());  // the marks are cleared for the next call
  }
}

TEST(SweptVolume, PreparedThesisSweepIsTheThesisMeasureBitForBit) {
  // ThesisSweep evaluates the thesis's measure from a tetrahedron list prepared once: its abs value
  // must be swept_volume_abs_thesis's bit for bit, for the field it was prepared for and for the
  // rescaled copies a solver evaluates next (with one plan, as the solver uses it). Its signed value
  // sums the same tetrahedra as swept_volume_signed in another order: equal to rounding, 1e-12
  // relative being the bound the thesis solver's report promises (swept_volume.h); the fields here
  // point into the wall, as wear does, so the tetrahedra do not cancel.
  Rng rng(5);
  const Mesh m = grid(16, 16, 0.05, 0.05, [](double x, double y) { return 0.4 + 0.003 * std::sin(90 * x) * std::cos(70 * y); });
  const VertexTriangles adj = build_vertex_triangles(static_cast<int>(m.x.size()), m.t);
  ThesisSweep sweep;
  for (const double size_m : {1e-3, 1e-7, 1e-11}) {
    std::vector<Vec3> d(m.x.size(), Vec3::Zero());
    std::vector<int> moved;
    for (size_t v = 0; v < m.x.size(); ++v)
      if (rng.u() < 0.2) {
        moved.push_back(static_cast<int>(v));
        d[v] = size_m * (Vec3(0, 0, -1) + 0.3 * rng.vec(1.0));
      }
    sweep.prepare(m.x, m.t, adj, moved);
    int64_t incidences = 0;
    for (int v : moved) incidences += adj.count(v);
    EXPECT_EQ(sweep.tetrahedra(), incidences);
    for (const double rescale : {1.0, 0.37, 2.9}) {
      for (int v : moved) d[v] *= rescale;
      std::vector<int> tris;
      incident_triangles(adj, moved, tris);
      const double reference = swept_volume_signed(m.x, m.t, d, tris);
      ASSERT_GT(reference, 0.0);
      EXPECT_EQ(sweep.abs_volume(d), swept_volume_abs_thesis(m.x, m.t, adj, d, moved));
      EXPECT_NEAR(sweep.signed_volume(d), reference, 1e-12 * reference) << "displacement " << size_m << " m";
    }
  }
  // A wall of fixed connectivity prepares the same moved set step after step while its vertices
  // move: with a connectivity id the tetrahedra are kept and only the positions read again. The
  // value must follow the moved vertices and a changed moved set (same id) must be listed afresh.
  {
    Mesh w = m;
    std::vector<Vec3> d(w.x.size(), Vec3::Zero());
    std::vector<int> moved = {20, 21, 37, 38, 39, 90};
    for (int v : moved) d[v] = 1e-6 * (Vec3(0, 0, -1) + 0.3 * rng.vec(1.0));
    for (int step = 0; step < 4; ++step) {
      if (step == 2) moved.push_back(91), d[91] = Vec3(0, 0, -2e-6);
      sweep.prepare(w.x, w.t, adj, moved, 77);
      EXPECT_EQ(sweep.abs_volume(d), swept_volume_abs_thesis(w.x, w.t, adj, d, moved)) << "step " << step;
      int64_t incidences = 0;
      for (int v : moved) incidences += adj.count(v);
      EXPECT_EQ(sweep.tetrahedra(), incidences);
      for (int v : moved) w.x[v] += d[v];  // the update moves them
    }
  }
  // Every vertex visited (the thesis's own loop): its value over the whole mesh, bit for bit.
  std::vector<Vec3> d(m.x.size(), Vec3::Zero());
  for (int v : {17, 18, 40, 41, 200}) d[v] = 1e-5 * (Vec3(0, 0, -1) + 0.3 * rng.vec(1.0));
  std::vector<int> all(m.x.size());
  for (size_t v = 0; v < all.size(); ++v) all[v] = static_cast<int>(v);
  sweep.prepare(m.x, m.t, adj, all);
  EXPECT_EQ(sweep.abs_volume(d), swept_volume_abs_thesis(m.x, m.t, d));
}

TEST(SweptVolume, BadTriangleIndexIsRejected) {
  EXPECT_THROW(build_vertex_triangles(3, {Vec3i(0, 1, 3)}), std::invalid_argument);
}

// ------------------------------------------------------------------------------------------------
// cubic root search

TEST(CubicRoot, PicksTheSmallestPositiveRoot) {
  // V(s) - T = (s - 1)(s - 2)(s - 3) with T = 6: V = s^3 - 6 s^2 + 11 s; roots 1, 2, 3 -> 1.
  const SweptCubic a{11.0, -6.0, 1.0};
  const CubicRoot ra = smallest_positive_root(a, 6.0, 1e-14);
  ASSERT_TRUE(ra.found);
  EXPECT_NEAR(ra.s, 1.0, 1e-12);
  // V = s^2 + s^3 (c1 = 0, rising from 0 through its s^2 term): V = 2 at s = 1.
  const CubicRoot rq = smallest_positive_root(SweptCubic{0.0, 1.0, 1.0}, 2.0, 1e-14);
  ASSERT_TRUE(rq.found);
  EXPECT_NEAR(rq.s, 1.0, 1e-12);
  // Linear and quadratic only.
  EXPECT_NEAR(smallest_positive_root(SweptCubic{2.0, 0.0, 0.0}, 3.0, 1e-14).s, 1.5, 1e-14);
  EXPECT_NEAR(smallest_positive_root(SweptCubic{0.0, 4.0, 0.0}, 1.0, 1e-14).s, 0.5, 1e-14);
  // Scales far from 1 (debris vectors are ~1e-12 m^3 and used as lengths).
  const CubicRoot rc = smallest_positive_root(SweptCubic{1e-12, 1e-20, 1e-30}, 1e-9, 1e-12);
  ASSERT_TRUE(rc.found);
  EXPECT_NEAR(SweptCubic({1e-12, 1e-20, 1e-30})(rc.s), 1e-9, 1e-21);
}

TEST(CubicRoot, ReportsNoRootAndTheBestScale) {
  // V = s - s^2 peaks at s = 1/2 with V = 1/4 < T = 1: no root; the best scale is the peak.
  const CubicRoot r = smallest_positive_root(SweptCubic{1.0, -1.0, 0.0}, 1.0, 1e-12);
  EXPECT_FALSE(r.found);
  EXPECT_NEAR(r.s, 0.5, 1e-15);
  // V - T = -(s + 1)(s - 2)(s - 3), T = 6: V = -s^3 + 4 s^2 - s has positive roots 2 and 3, but V
  // first falls below zero (V'(0) < 0: the field points out of the wall): not a wear step.
  const CubicRoot out = smallest_positive_root(SweptCubic{-1.0, 4.0, -1.0}, 6.0, 1e-12);
  EXPECT_FALSE(out.found);
  EXPECT_EQ(out.s, 0.0);
  // V = s (s - 2)^2 rises to 32/27 at s = 2/3, falls back to 0 at s = 2 and rises again: V = 2 has
  // a root near s = 2.9, past the fold. Not taken; the best is the top of the rising branch.
  const CubicRoot fold = smallest_positive_root(SweptCubic{4.0, -4.0, 1.0}, 2.0, 1e-12);
  EXPECT_FALSE(fold.found);
  EXPECT_NEAR(fold.s, 2.0 / 3.0, 1e-15);
  // V decreasing from 0: nothing positive is reachable; do not move.
  const CubicRoot z = smallest_positive_root(SweptCubic{-1.0, 0.0, -1.0}, 1.0, 1e-12);
  EXPECT_FALSE(z.found);
  EXPECT_EQ(z.s, 0.0);
  // V identically zero (a field that moves nothing).
  EXPECT_FALSE(smallest_positive_root(SweptCubic{0.0, 0.0, 0.0}, 1.0, 1e-12).found);
}

TEST(CubicRoot, DoubleRootAtAFlatInflectionIsFoundWithoutDividingByZero) {
  // V = (s - 1)^3 + 1 = s^3 - 3 s^2 + 3 s: V'(1) = 0 exactly at the root V(1) = 1.
  const CubicRoot r = smallest_positive_root(SweptCubic{3.0, -3.0, 1.0}, 1.0, 1e-15);
  ASSERT_TRUE(r.found);
  EXPECT_NEAR(SweptCubic({3.0, -3.0, 1.0})(r.s), 1.0, 1e-15);
  EXPECT_TRUE(std::isfinite(r.s));
}

// ------------------------------------------------------------------------------------------------
// solvers

struct Problem {
  Mesh m;
  VertexTriangles adj;
  std::vector<Vec3> d;
  double target;
};

// The thesis Fig. 6.3 test: a randomised mesh, random displacements and a random target, the
// latter two multiplied by f. Same design as python/tetwear/experiments/studies/convergence.py: n x n cells of
// size h on the unit square, corners jittered by 0.3 h sideways and up to h in height; each vertex
// displaced by f A h (U(-1,1), U(-1,1), U(-1,0)) with A = 5 element sizes; target f A h U(0.5,1.5).
Problem random_problem(uint64_t seed, double f, int n = 8) {
  Rng rng(seed);
  Problem p;
  const double h = 1.0 / n, A = 5.0;
  p.m = grid(n, n, 1.0, 1.0);
  for (auto& x : p.m.x) x += Vec3(rng.u(-0.3, 0.3) * h, rng.u(-0.3, 0.3) * h, rng.u(0.0, 1.0) * h);
  p.adj = build_vertex_triangles(static_cast<int>(p.m.x.size()), p.m.t);
  for (size_t i = 0; i < p.m.x.size(); ++i)
    p.d.push_back(f * A * h * Vec3(rng.u(-1.0, 1.0), rng.u(-1.0, 1.0), rng.u(-1.0, 0.0)));
  p.target = f * A * h * rng.u(0.5, 1.5);
  return p;
}

TEST(ThesisSolver, IsTheThesisProcedureBitForBit) {
  // Against the literal transcription of appendix D.2, on the random problem at three severities:
  // the same final displacements, bit for bit, and the same number of calls.
  for (double f : {1e-3, 0.1, 0.5}) {
    Problem p = random_problem(42, f);
    ThesisReference ref(p.m);
    const std::vector<Vec3> expected = ref.move(p.d, p.target, 15);
    const ThesisSolver solver;
    const SweptMesh sm{p.m.x, p.m.t, p.adj};
    std::vector<Vec3> d = p.d;
    const SolveReport r = solver.solve(sm, all_vertices(p.m.x.size()), d, p.target);
    EXPECT_EQ(r.evaluations, ref.calls) << "f = " << f;
    for (size_t i = 0; i < d.size(); ++i)
      ASSERT_EQ(std::memcmp(d[i].data(), expected[i].data(), sizeof(Vec3)), 0) << "vertex " << i << " f = " << f;
  }
}

TEST(ThesisSolver, ConvergesInTwoCallsWhenTheVolumeIsLinear) {
  // A rigid translation sweeps V(s) = A h s: one rescaling hits the target to rounding.
  const Mesh m = grid(4, 4, 1.0, 1.0);
  const VertexTriangles adj = build_vertex_triangles(static_cast<int>(m.x.size()), m.t);
  std::vector<Vec3> d(m.x.size(), Vec3(0, 0, -1e-3));
  const SolveReport r = ThesisSolver().solve({m.x, m.t, adj}, all_vertices(m.x.size()), d, 2e-5);
  EXPECT_EQ(r.status, SolveStatus::converged);
  EXPECT_EQ(r.evaluations, 2);
  EXPECT_EQ(r.rescalings, 1);
  EXPECT_NEAR(r.swept_signed_m3, 2e-5, 1e-6 * 2e-5);
  EXPECT_NEAR(d[0].z(), -2e-5, 1e-18);
}

TEST(ThesisSolver, SevereFieldsHitTheLimitAndSayIt) {
  // At f = 1 the fixed-point iteration target/actual does not settle (thesis Fig. 6.3: from about
  // 0.86 on it never does): 15 rescalings, 16 calls, limit reached, the last field kept.
  Problem p = random_problem(42, 1.0);
  std::vector<Vec3> d = p.d;
  const SolveReport r = ThesisSolver().solve({p.m.x, p.m.t, p.adj}, all_vertices(p.m.x.size()), d, p.target);
  EXPECT_EQ(r.status, SolveStatus::limit_reached);
  EXPECT_TRUE(r.failed());
  EXPECT_EQ(r.evaluations, 16);
  EXPECT_EQ(r.rescalings, 15);
  EXPECT_GT(std::abs(r.matched_m3 / r.target_m3 - 1.0), 1e-6);
  // The exact solver solves the same problem (without its step limit: these moves are several
  // element sizes, which the limit refuses, as checked next).
  ExactSolverParams free;
  free.max_move_edge_fraction = 0.0;
  std::vector<Vec3> e = p.d;
  const SolveReport x = ExactSolver(free).solve({p.m.x, p.m.t, p.adj}, all_vertices(p.m.x.size()), e, p.target);
  EXPECT_EQ(x.status, SolveStatus::converged);
  EXPECT_LE(x.relative_error(), 1e-9);
  std::vector<Vec3> e2 = p.d;
  EXPECT_EQ(ExactSolver().solve({p.m.x, p.m.t, p.adj}, all_vertices(p.m.x.size()), e2, p.target).status,
            SolveStatus::step_limited);
}

TEST(ThesisSolver, ZeroVolumeFieldMovesNothing) {
  // In-plane displacements sweep nothing; the thesis would divide by zero.
  const Mesh m = grid(2, 2, 1.0, 1.0);
  const VertexTriangles adj = build_vertex_triangles(static_cast<int>(m.x.size()), m.t);
  std::vector<Vec3> d(m.x.size(), Vec3::Zero());
  d[4] = Vec3(0.1, 0.0, 0.0);
  const SolveReport r = ThesisSolver().solve({m.x, m.t, adj}, {4}, d, 1e-3);
  EXPECT_EQ(r.status, SolveStatus::no_solution);
  EXPECT_EQ(d[4], Vec3::Zero());
}

TEST(ThesisSolver, SignedReportMatchesASeparatePassOnTheFinalField) {
  const Problem p = random_problem(21, 0.05);
  std::vector<Vec3> d = p.d;
  const std::vector<int> moved = all_vertices(p.m.x.size());
  const SolveReport r = ThesisSolver().solve({p.m.x, p.m.t, p.adj}, moved, d, p.target);
  ASSERT_GT(r.evaluations, 1);
  const double separate = swept_volume_signed(p.m.x, p.m.t, d);
  EXPECT_NEAR(r.swept_signed_m3, separate, 1e-12 * std::abs(separate));
}

TEST(ExactSolver, ReportedVolumeIsASeparatePassOnTheFinalField) {
  // The exact solver reports the cubic at its scale instead of summing the tetrahedra again: the
  // two must agree to rounding (1e-12 relative) on moderate and on severe, folding-prone fields.
  for (uint64_t seed : {21u, 22u})
    for (double f : {0.05, 0.5}) {
      const Problem p = random_problem(seed, f);
      std::vector<Vec3> d = p.d;
      const std::vector<int> moved = all_vertices(p.m.x.size());
      const SolveReport r = ExactSolver().solve({p.m.x, p.m.t, p.adj}, moved, d, p.target);
      ASSERT_EQ(r.evaluations, 1);
      const double separate = swept_volume_signed(p.m.x, p.m.t, d);
      EXPECT_NEAR(r.swept_signed_m3, separate, 1e-12 * std::abs(separate)) << "seed " << seed << " f " << f;
    }
}

// triangle_swept_cubic leaves out the terms that are exactly zero (stage 0's second- and
// third-order terms, stage 1's third-order term), and swept_volume_cubic the expansion of triangles
// with at most one moving corner. The coefficients must be bit for bit those of the full
// three-stage expansion written out here, which adds every term.
TEST(SweptVolume, CubicIsTheFullExpansionBitForBit) {
  auto full = [](const Vec3 p[3], const Vec3 d[3], const int id[3]) {
    int order[3] = {0, 1, 2};
    std::sort(order, order + 3, [&](int a, int b) { return id[a] < id[b]; });
    const Vec3 a0 = p[1] - p[0], b0 = p[2] - p[0];
    const Vec3 n0 = a0.cross(b0);
    Vec3 u[3] = {Vec3::Zero(), Vec3::Zero(), Vec3::Zero()};
    SweptCubic c;
    for (int k = 0; k < 3; ++k) {
      const int m = order[k];
      const Vec3 a1 = u[1] - u[0], b1 = u[2] - u[0];
      c.c1 += d[m].dot(n0);
      c.c2 += d[m].dot(a0.cross(b1) + a1.cross(b0));
      c.c3 += d[m].dot(a1.cross(b1));
      u[m] = d[m];
    }
    c.c1 /= -6.0, c.c2 /= -6.0, c.c3 /= -6.0;
    return c;
  };
  Rng rng(41);
  const int perms[6][3] = {{0, 1, 2}, {0, 2, 1}, {1, 0, 2}, {1, 2, 0}, {2, 0, 1}, {2, 1, 0}};
  int compared = 0;
  for (int trial = 0; trial < 3000; ++trial) {
    Vec3 p[3], d[3];
    const double scale = std::pow(10.0, rng.u(-3.0, 1.0)), reach = std::pow(10.0, rng.u(-14.0, -1.0));
    for (int k = 0; k < 3; ++k) {
      p[k] = Vec3(rng.u(0.5, 1.5), rng.u(-1.0, 1.0), rng.u(-1.0, 1.0)) * scale;
      // Some corners do not move (exact zeros), some move along an axis (zero components).
      const int kind = static_cast<int>(rng.u() * 3.0);
      d[k] = kind == 0 ? Vec3(Vec3::Zero()) : kind == 1 ? Vec3(0.0, 0.0, -reach) : rng.vec(reach);
    }
    for (const auto& perm : perms) {
      const int id[3] = {10 + perm[0], 10 + perm[1], 10 + perm[2]};
      const SweptCubic a = triangle_swept_cubic(p, d, id), b = full(p, d, id);
      ASSERT_EQ(std::memcmp(&a.c1, &b.c1, sizeof(double)), 0) << "trial " << trial;
      ASSERT_EQ(std::memcmp(&a.c2, &b.c2, sizeof(double)), 0) << "trial " << trial;
      ASSERT_EQ(std::memcmp(&a.c3, &b.c3, sizeof(double)), 0) << "trial " << trial;
      ++compared;
    }
  }
  EXPECT_EQ(compared, 18000);
  // Over a patch, where most triangles have one moving corner (swept_volume_cubic takes those
  // without the expansion), the sums must be the full expansions' sums in the same order.
  const Mesh m = grid(12, 9, 0.3, 0.2, [](double x, double y) { return 0.01 * std::sin(9 * x) * y; });
  for (int trial = 0; trial < 200; ++trial) {
    std::vector<Vec3> d(m.x.size(), Vec3::Zero());
    std::vector<int> moved;
    for (size_t v = 0; v < m.x.size(); ++v)
      if (rng.u() < 0.15) {
        d[v] = rng.u() < 0.5 ? Vec3(0.0, 0.0, -1e-9 * rng.u(0.1, 1.0)) : rng.vec(1e-9);
        moved.push_back(static_cast<int>(v));
      }
    if (moved.empty()) continue;
    const VertexTriangles adj = build_vertex_triangles(static_cast<int>(m.x.size()), m.t);
    std::vector<int> incident;
    incident_triangles(adj, moved, incident);
    SweptCubic expect;
    for (int t : incident) {
      Vec3 p[3], dd[3];
      int id[3];
      for (int k = 0; k < 3; ++k) id[k] = m.t[t][k], p[k] = m.x[id[k]], dd[k] = d[id[k]];
      const SweptCubic ct = full(p, dd, id);
      expect.c1 += ct.c1, expect.c2 += ct.c2, expect.c3 += ct.c3;
    }
    const SweptCubic got = swept_volume_cubic(m.x, m.t, d, incident);
    ASSERT_EQ(std::memcmp(&got.c1, &expect.c1, sizeof(double)), 0) << "patch trial " << trial;
    ASSERT_EQ(std::memcmp(&got.c2, &expect.c2, sizeof(double)), 0) << "patch trial " << trial;
    ASSERT_EQ(std::memcmp(&got.c3, &expect.c3, sizeof(double)), 0) << "patch trial " << trial;
    // Read from a contact mesh's records (the wall's path): the same corners, the same bits.
    const TriangleMesh records(m.x, m.t);
    const SweptCubic rec = swept_volume_cubic(records, d, incident);
    ASSERT_EQ(std::memcmp(&rec.c1, &expect.c1, sizeof(double)), 0) << "records trial " << trial;
    ASSERT_EQ(std::memcmp(&rec.c2, &expect.c2, sizeof(double)), 0) << "records trial " << trial;
    ASSERT_EQ(std::memcmp(&rec.c3, &expect.c3, sizeof(double)), 0) << "records trial " << trial;
  }
}

TEST(SweptVolume, SortUniqueMatchesSortAndUniqueOnDenseAndSparseIds) {
  std::mt19937 rng(5);
  for (int n : {1, 7, 300, 5000})
    for (int range : {n, 3 * n, 1000 * n}) {
      std::uniform_int_distribution<int> pick(0, range - 1);
      std::vector<int> ids(n);
      for (int& v : ids) v = pick(rng);
      std::vector<int> expect = ids;
      std::sort(expect.begin(), expect.end());
      expect.erase(std::unique(expect.begin(), expect.end()), expect.end());
      IdMarks mark;
      mark.reserve_ids(static_cast<size_t>(range));
      sort_unique(ids, mark);
      EXPECT_EQ(ids, expect) << "n " << n << " range " << range;
      EXPECT_TRUE(mark.all_clear()) << "marks left set, n " << n << " range " << range;
    }
}

TEST(ExactSolver, EdgeBoundsFromTheTravelGiveTheUnboundedAnswersBitForBit) {
  // One solver keeps each vertex's shortest edge and bounds it by the travel since; a fresh solver
  // per update measures every fan. Over a run of updates whose fields grow until the edge limit
  // binds (and binds at vertices measured long before), both must move every vertex by the same
  // bits and report the same status. A bound that overstated an edge would let the kept solver
  // skip a limit the fresh one applies.
  auto same_bits = [](const Vec3& a, const Vec3& b) { return std::memcmp(a.data(), b.data(), sizeof(Vec3)) == 0; };
  Problem p = random_problem(9, 1e-3);
  TriangleMesh records(p.m.x, p.m.t);  // every move goes through it: its travel bounds them
  const ExactSolver kept;
  std::vector<int> moved = all_vertices(p.m.x.size());
  int limited = 0, unlimited = 0;
  Rng rng(3);
  for (int update = 0; update < 60; ++update) {
    // Mostly small fields (the bound answers), some large ones (the limit binds).
    const double f = update % 7 == 6 ? 2.0 : 1e-3 * rng.u(0.5, 1.5);
    std::vector<Vec3> field(p.m.x.size());
    for (auto& d : field) d = f * (1.0 / 8) * Vec3(rng.u(-0.2, 0.2), rng.u(-0.2, 0.2), rng.u(-1.0, 0.0));
    const double target = 0.5 * f * (1.0 / 8) * rng.u(0.5, 1.5);
    std::vector<Vec3> a = field, b = field;
    const SweptMesh with_travel{records.vertices(), p.m.t, p.adj, 77, &records};
    const SweptMesh without{records.vertices(), p.m.t, p.adj};
    const SolveReport ra = kept.solve(with_travel, moved, a, target);
    const SolveReport rb = ExactSolver().solve(without, moved, b, target);
    ASSERT_EQ(ra.status, rb.status) << "update " << update;
    for (size_t v = 0; v < a.size(); ++v) ASSERT_TRUE(same_bits(a[v], b[v])) << "update " << update << " vertex " << v;
    (ra.status == SolveStatus::step_limited ? limited : unlimited) += 1;
    std::vector<Vec3> to(a.size());
    for (size_t v = 0; v < a.size(); ++v) to[v] = records.vertices()[v] + a[v];
    records.move_vertices(moved, to);
  }
  EXPECT_GT(limited, 0);
  EXPECT_GT(unlimited, 30);
}

TEST(ExactSolver, AnEdgeThatShortenedAfterItWasMeasuredStillLimitsTheMove) {
  // The centre vertex's shortest edge (h) is measured; a neighbour then moves 0.2 h towards it
  // (edge 0.8 h, travel 0.2 h); a field that would move the centre 0.9 h must be limited. A bound
  // that ignored the travel (h > 0.9 h) would let it through.
  Mesh m = grid(4, 4, 1.0, 1.0);
  const double h = 0.25;
  const VertexTriangles adj = build_vertex_triangles(static_cast<int>(m.x.size()), m.t);
  const int centre = 2 * 5 + 2, neighbour = 1 * 5 + 2;  // (0.5, 0.5) and (0.5, 0.25)
  TriangleMesh records(m.x, m.t);
  const ExactSolver kept;
  std::vector<int> moved = {centre};
  std::vector<Vec3> d(m.x.size(), Vec3::Zero());
  d[centre] = Vec3(0.0, 0.0, -1e-6);
  const SolveReport first = kept.solve(SweptMesh{m.x, m.t, adj, 5, &records}, moved, d, 1e-9);
  ASSERT_EQ(first.status, SolveStatus::converged);
  m.x[centre] += d[centre];
  records.move_vertices({centre}, {m.x[centre]});
  m.x[neighbour] += Vec3(0.0, 0.2 * h, 0.0);
  records.move_vertices({neighbour}, {m.x[neighbour]});
  ASSERT_NEAR(records.vertex_travel_m(), d[centre].norm() + 0.2 * h, 1e-15);  // the travel the bound sees
  std::vector<Vec3> field(m.x.size(), Vec3::Zero());
  field[centre] = Vec3(0.0, 0.0, -0.9 * h);
  std::vector<int> all(m.t.size());
  for (size_t t = 0; t < all.size(); ++t) all[t] = static_cast<int>(t);
  const double target = swept_volume_cubic(m.x, m.t, field, all)(1.0);  // the root: s = 1
  std::vector<Vec3> a = field, b = field;
  const SolveReport ra = kept.solve(SweptMesh{m.x, m.t, adj, 5, &records}, moved, a, target);
  const SolveReport rb = ExactSolver().solve(SweptMesh{m.x, m.t, adj}, moved, b, target);
  EXPECT_EQ(rb.status, SolveStatus::step_limited);
  EXPECT_EQ(ra.status, SolveStatus::step_limited);
  EXPECT_EQ(std::memcmp(a[centre].data(), b[centre].data(), sizeof(Vec3)), 0);
  EXPECT_NEAR(a[centre].norm(), 0.8 * h, 1e-12);
}

TEST(ExactSolver, MatchesTheTargetTo1e9AcrossSeverities) {
  for (uint64_t seed : {1u, 2u, 3u})
    for (double f : {1e-4, 1e-2, 0.3, 1.0}) {
      Problem p = random_problem(seed, f);
      std::vector<Vec3> d = p.d;
      ExactSolverParams free;  // the solver itself, without the wall's step limit
      free.max_move_edge_fraction = 0.0;
      const SolveReport r = ExactSolver(free).solve({p.m.x, p.m.t, p.adj}, all_vertices(p.m.x.size()), d, p.target);
      ASSERT_EQ(r.status, SolveStatus::converged) << "seed " << seed << " f " << f;
      // Checked on tetrahedra summed afresh from the final field, not on the polynomial.
      EXPECT_LE(std::abs(swept_volume_signed(p.m.x, p.m.t, d) - p.target), 1e-9 * p.target);
      // The field keeps its directions: a uniform positive scale.
      EXPECT_GT(r.scale, 0.0);
      EXPECT_NEAR(d[5].x(), r.scale * p.d[5].x(), 1e-15 * std::abs(d[5].x()));
    }
}

TEST(ExactSolver, FieldThatCannotReachTheTargetIsAFailureNotANan) {
  const Mesh m = grid(2, 2, 1.0, 1.0);
  const VertexTriangles adj = build_vertex_triangles(static_cast<int>(m.x.size()), m.t);
  std::vector<Vec3> d(m.x.size(), Vec3::Zero());
  d[4] = Vec3(0.1, 0.0, 0.0);  // in plane: V(s) = 0 for all s
  const SolveReport r = ExactSolver().solve({m.x, m.t, adj}, {4}, d, 1e-3);
  EXPECT_EQ(r.status, SolveStatus::no_solution);
  EXPECT_TRUE(r.failed());
  EXPECT_TRUE(std::isfinite(d[4].x()));
}

TEST(ExactSolver, AStepLongerThanAnEdgeIsLimitedAndReported) {
  // One right triangle with unit legs; pushing corner 0 in by h sweeps h / 6. A target of 1 m^3
  // needs h = 6 m, six times the shortest edge at that corner: the step stops at h = 1 m (V = 1/6)
  // and the update is reported as step_limited (a failure), not applied as a folded surface.
  const Mesh m{{{0, 0, 0}, {1, 0, 0}, {0, 1, 0}}, {{0, 1, 2}}};
  const VertexTriangles adj = build_vertex_triangles(3, m.t);
  std::vector<Vec3> d(3, Vec3::Zero());
  d[0] = Vec3(0, 0, -1e-3);
  const SolveReport r = ExactSolver().solve({m.x, m.t, adj}, {0}, d, 1.0);
  EXPECT_EQ(r.status, SolveStatus::step_limited);
  EXPECT_TRUE(r.failed());
  EXPECT_NEAR(d[0].z(), -1.0, 1e-12);
  EXPECT_NEAR(r.swept_signed_m3, 1.0 / 6.0, 1e-12);
  // Without the limit the root is taken.
  ExactSolverParams free;
  free.max_move_edge_fraction = 0.0;
  std::vector<Vec3> e(3, Vec3::Zero());
  e[0] = Vec3(0, 0, -1e-3);
  const SolveReport q = ExactSolver(free).solve({m.x, m.t, adj}, {0}, e, 1.0);
  EXPECT_EQ(q.status, SolveStatus::converged);
  EXPECT_NEAR(e[0].z(), -6.0, 1e-9);
}

TEST(Solvers, RegistryByName) {
  EXPECT_EQ(make_displacement_solver("thesis")->name(), "thesis");
  EXPECT_EQ(make_displacement_solver("exact")->name(), "exact");
  EXPECT_THROW(make_displacement_solver("newton"), std::invalid_argument);
}

// ------------------------------------------------------------------------------------------------
// the wall

WallContactRecord contact(int triangle, const Vec3& point, const Vec3& normal = Vec3::UnitZ()) {
  WallContactRecord c;
  c.feature = triangle;
  c.point_body = point;
  c.normal_body = normal;
  return c;
}

std::vector<Vec3> displacement_of(const SurfaceWall& w) {
  std::vector<Vec3> d(w.vertices().size());
  for (size_t i = 0; i < d.size(); ++i) d[i] = w.vertices()[i] - w.original_vertices()[i];
  return d;
}

bool same_bits(const Vec3& a, const Vec3& b) { return std::memcmp(a.data(), b.data(), sizeof(Vec3)) == 0; }

TEST(SurfaceWall, DebrisIsSharedByBarycentricWeightsAlongTheInwardNormal) {
  // One triangle of area 1/2; a contact at barycentric (0.6, 0.3, 0.1) deposits Q. The vertices move
  // along -n with depths in the ratio 6 : 3 : 1 (thesis section 5.2.1), and the swept volume is Q.
  const Mesh m{{{0, 0, 0}, {1, 0, 0}, {0, 1, 0}}, {{0, 1, 2}}};
  SurfaceWallParams p;
  p.solver = "exact";
  SurfaceWall w(m.x, m.t, p);
  const Vec3 point = 0.6 * m.x[0] + 0.3 * m.x[1] + 0.1 * m.x[2];
  w.deposit(contact(0, point), 1e-4);
  EXPECT_EQ(w.vertices()[0], m.x[0]);  // nothing moves before the update
  w.end_step(0.0, 0);
  const auto d = displacement_of(w);
  EXPECT_NEAR(d[1].z() / d[0].z(), 0.5, 1e-12);
  EXPECT_NEAR(d[2].z() / d[0].z(), 1.0 / 6.0, 1e-12);
  for (const auto& v : d) EXPECT_EQ(v.head<2>(), Eigen::Vector2d::Zero());
  // Depths are linear in position (three vertices all move -z), V = A * mean depth exactly.
  EXPECT_NEAR(-0.5 * (d[0].z() + d[1].z() + d[2].z()) / 3.0, 1e-4, 1e-4 * 1e-12);
  EXPECT_NEAR(w.stats().swept_applied_m3, 1e-4, 1e-4 * 1e-12);
  EXPECT_EQ(w.stats().updates, 1);
  EXPECT_EQ(w.stats().solver_failures, 0);
  EXPECT_DOUBLE_EQ(w.triangle_debris_m3()[0], 1e-4);
  // A contact beyond a corner gives all of its debris to that corner.
  SurfaceWall w2(m.x, m.t, p);
  w2.deposit(contact(0, Vec3(-0.2, -0.1, 0.0)), 1e-4);
  w2.update(0.0, 0);
  const auto d2 = displacement_of(w2);
  EXPECT_LT(d2[0].z(), 0.0);
  EXPECT_EQ(d2[1], Vec3::Zero());
  EXPECT_EQ(d2[2], Vec3::Zero());
}

TEST(SurfaceWall, RejectsBadInput) {
  const Mesh m = grid(2, 2, 1.0, 1.0);
  SurfaceWallParams p;
  p.update_interval_steps = 0;
  EXPECT_THROW(SurfaceWall(m.x, m.t, p), std::invalid_argument);
  p.update_interval_steps = 1;
  p.solver = "nope";
  EXPECT_THROW(SurfaceWall(m.x, m.t, p), std::invalid_argument);
  SurfaceWall w(m.x, m.t);
  EXPECT_THROW(w.deposit(contact(99, Vec3::Zero()), 1e-6), std::out_of_range);
  EXPECT_THROW(w.deposit(contact(0, Vec3::Zero()), -1.0), std::invalid_argument);
  EXPECT_THROW(w.set_periodic_companions({{0, 0}}), std::invalid_argument);
  EXPECT_THROW(w.set_periodic_companions({{0, 100}}), std::invalid_argument);
  Mesh flat = m;
  flat.x[1] = flat.x[0];  // triangle 0 degenerate
  EXPECT_THROW(SurfaceWall(flat.x, flat.t), std::invalid_argument);
}

TEST(SurfaceWall, UpdatesEveryNSteps) {
  const Mesh m = grid(4, 4, 1.0, 1.0);
  SurfaceWallParams p;
  p.update_interval_steps = 3;
  p.solver = "exact";
  SurfaceWall w(m.x, m.t, p);
  for (int step = 0; step < 3; ++step) {
    w.deposit(contact(10, Vec3(0.4, 0.3, 0.0)), 1e-6);
    w.end_step(1e-3 * step, step);
    if (step < 2) {
      EXPECT_EQ(w.stats().updates, 0) << step;
      EXPECT_EQ(displacement_of(w)[6], Vec3::Zero());
    }
  }
  EXPECT_EQ(w.stats().updates, 1);
  EXPECT_NEAR(w.stats().swept_applied_m3, 3e-6, 3e-6 * 1e-9);
  EXPECT_EQ(w.stats().debris_pending_m3, 0.0);
}

// Sliding sphere (docs/validation.md) driven kinematically: a sphere pressed with constant normal
// force W slides at constant speed v along a line on a flat plate; each step its contact deposits
// the Archard debris of core/wear.h at the contact point. After time t the wall must have lost
// V = a K W v t / H. `exact` matches each update to 1e-9, so the total to 1e-9; `thesis` is
// reported and held to what it is: here every tetrahedron is positive (vertical moves of a flat
// mesh keep the projected areas), V(s) is linear, and it converges in two calls per update.
struct SlidingRun {
  double expected = 0.0;
  SurfaceWallStats stats;
  double removed = 0.0;
  int64_t histogram2 = 0;
};

SlidingRun slide(const std::string& solver, const std::function<double(double, double)>& height = nullptr) {
  const int nx = 60, ny = 12;
  const double lx = 0.6, ly = 0.12;
  const Mesh m = grid(nx, ny, lx, ly, height);
  SurfaceWallParams p;
  p.solver = solver;
  SurfaceWall w(m.x, m.t, p);
  ArchardWear law;
  law.coefficient = 1e-6, law.hardness_pa = 50.0, law.acceleration = 5.0;  // Q = 8e-11 m^3 per step
  const double W = 20.0, v = 0.4, dt = 1e-3, y = 0.0537;
  const int steps = 1000;
  for (int k = 0; k < steps; ++k) {
    const double x = 0.05 + v * dt * k;
    const int i = static_cast<int>(x / (lx / nx)), j = static_cast<int>(y / (ly / ny));
    const double u = x / (lx / nx) - i, q = y / (ly / ny) - j;
    const int tri = 2 * (j * nx + i) + (u >= q ? 0 : 1);
    const Vec3i& t = m.t[tri];
    const Vec3 a = w.vertices()[t[0]], b = w.vertices()[t[1]], c = w.vertices()[t[2]];
    const Vec3 n = (b - a).cross(c - a).normalized();
    // The contact point on the current triangle under (x, y).
    const double z = a.z() - (n.x() * (x - a.x()) + n.y() * (y - a.y())) / n.z();
    WallContactRecord rec = contact(tri, Vec3(x, y, z), n);
    rec.normal_force = W, rec.tangential_speed = v, rec.dt = dt;
    w.deposit(rec, law.debris_volume(rec));
    w.end_step(dt * (k + 1), k);
  }
  SlidingRun r;
  r.expected = law.acceleration * law.coefficient * W * v * (steps * dt) / law.hardness_pa;  // a K W v t / H
  r.stats = w.stats();
  r.removed = w.removed_volume_m3();
  r.histogram2 = w.evaluation_histogram().size() > 2 ? w.evaluation_histogram()[2] : 0;
  return r;
}

TEST(SurfaceWall, SlidingSphereRemovesAKWvtOverHWithTheExactSolver) {
  const SlidingRun r = slide("exact");
  ASSERT_GT(r.expected, 0.0);
  EXPECT_NEAR(r.stats.debris_received_m3, r.expected, 1e-12 * r.expected);  // summation of 1000 equal terms
  EXPECT_NEAR(r.stats.swept_applied_m3, r.expected, 1e-9 * r.expected);
  // The volume between the original and the final surface: additive over updates (signed volumes
  // of a surface whose moved vertices are interior), so the same to rounding.
  EXPECT_NEAR(r.removed, r.expected, 1e-9 * r.expected);
  EXPECT_LE(r.stats.max_relative_error, 1e-9);
  EXPECT_EQ(r.stats.solver_failures, 0);
  EXPECT_EQ(r.stats.updates, 1000);
}

TEST(SurfaceWall, SlidingSphereWithTheThesisSolverStaysWithinItsTolerance) {
  const SlidingRun r = slide("thesis");
  const double err = std::abs(r.stats.swept_applied_m3 - r.expected) / r.expected;
  RecordProperty("thesis_flat_relative_error", std::to_string(err));
  std::printf("[ thesis ] sliding sphere, flat plate: |V - aKWvt/H| / V = %.3g, max per update %.3g, failures %lld\n",
              err, r.stats.max_relative_error, static_cast<long long>(r.stats.solver_failures));
  EXPECT_EQ(r.stats.solver_failures, 0);
  EXPECT_EQ(r.histogram2, 1000);  // every update: two calls (linear V)
  EXPECT_LE(r.stats.max_relative_error, 1e-6);  // its tolerance
  EXPECT_LE(err, 1e-6);
}

TEST(SurfaceWall, SlidingSphereOnAWavySurface) {
  // On a curved surface neighbouring triangles tilt against each other, the normal share of a
  // vertex is not along every incident triangle's normal, and V(s) is no longer linear. `exact`
  // still matches to 1e-9; the thesis's absolute measure counts tetrahedra of either sign as
  // removal, so its swept volume can differ from the debris by more than its 1e-6 tolerance
  // without any warning: that difference is measured here and bounded by what it is.
  auto wavy = [](double x, double y) { return 0.004 * std::sin(40.0 * x) * std::cos(50.0 * y); };
  const SlidingRun e = slide("exact", wavy);
  EXPECT_NEAR(e.stats.swept_applied_m3, e.expected, 1e-9 * e.expected);
  EXPECT_EQ(e.stats.solver_failures, 0);
  const SlidingRun t = slide("thesis", wavy);
  const double err = std::abs(t.stats.swept_applied_m3 - t.expected) / t.expected;
  RecordProperty("thesis_wavy_relative_error", std::to_string(err));
  std::printf("[ thesis ] sliding sphere, wavy plate: |V - aKWvt/H| / V = %.3g, max per update %.3g, failures %lld\n",
              err, t.stats.max_relative_error, static_cast<long long>(t.stats.solver_failures));
  EXPECT_LE(err, 1e-3);
}

TEST(SurfaceWall, ThesisSolverLosesTinyUpdatesToRoundingAwayFromTheOrigin) {
  // The thesis's measure works from positions and starts from the debris vectors themselves (m^3
  // used as m). For a mesh at z = 0.5 m (ulp 1.1e-16 m) and 1e-16 m^3 of debris per update, the
  // first trial moves are below one ulp and later ones resolve the volume to ~1e-6 only, its own
  // tolerance: most updates end at the limit or find no volume at all. This is the regime of the
  // thesis's screen (debris ~1e-15 m^3 per contact and step, bars 0.5 m up). The exact solver works
  // with displacements, not positions, and matches every update to 1e-9. Both outcomes are
  // asserted as measured, so a change in either shows.
  const Mesh base = grid(45, 5, 0.75, 0.04);
  Mesh m = base;
  for (auto& x : m.x) x += Vec3(0.5, 0.1, 0.5);
  SurfaceWallStats st[2];
  double removed[2];
  int k = 0;
  for (const std::string solver : {"thesis", "exact"}) {
    SurfaceWallParams p;
    p.solver = solver;
    SurfaceWall w(m.x, m.t, p);
    Rng rng(1);
    for (int step = 0; step < 100; ++step) {
      const int tri = static_cast<int>(rng.u() * m.t.size());
      const Vec3i& t = m.t[tri];
      w.deposit(contact(tri, (m.x[t[0]] + m.x[t[1]] + m.x[t[2]]) / 3.0), 1e-16 * (0.5 + rng.u()));
      w.end_step(step * 1e-5, step);
    }
    removed[k] = w.removed_volume_m3();
    st[k++] = w.stats();
    std::printf("[ %s ] 1e-16 m^3 updates 0.5 m from the origin: %lld of %lld failed, total |V - Q| / Q = %.3g\n",
                solver.c_str(), static_cast<long long>(w.stats().solver_failures),
                static_cast<long long>(w.stats().updates),
                std::abs(w.stats().swept_applied_m3 - w.stats().debris_received_m3) / w.stats().debris_received_m3);
  }
  EXPECT_GT(st[0].solver_failures, 50);
  EXPECT_EQ(st[1].solver_failures, 0);
  EXPECT_NEAR(st[1].swept_applied_m3, st[1].debris_received_m3, 1e-9 * st[1].debris_received_m3);
  EXPECT_NEAR(removed[1], st[1].debris_received_m3, 1e-9 * st[1].debris_received_m3);
  EXPECT_LE(st[1].max_relative_error, 1e-9);
}

TEST(SurfaceWall, PeriodicCompanionsMoveIdentically) {
  // A plate periodic in y: vertex (i, 0) and (i, ny) are one point. Debris on a triangle at the
  // y = 0 edge moves both copies by the same (summed) displacement, bit for bit; the swept volume
  // (both sides' triangles) equals the debris.
  const int nx = 6, ny = 4;
  const Mesh m = grid(nx, ny, 0.6, 0.4);
  for (const std::string solver : {"exact", "thesis"}) {
    SurfaceWallParams p;
    p.solver = solver;
    SurfaceWall w(m.x, m.t, p);
    EXPECT_EQ(w.find_periodic_companions(1, 0.4, 1e-9), nx + 1);
    // Cell (2, 0), triangle 2 * 2: corners (2,0), (3,0), (3,1).
    w.deposit(contact(4, Vec3(0.27, 0.02, 0.0)), 2e-6);
    w.update(0.0, 0);
    const auto d = displacement_of(w);
    const int a = 2, a_top = ny * (nx + 1) + 2, b = 3, b_top = ny * (nx + 1) + 3;
    EXPECT_LT(d[a].z(), 0.0);
    EXPECT_TRUE(same_bits(d[a], d[a_top])) << solver;
    EXPECT_TRUE(same_bits(d[b], d[b_top])) << solver;
    EXPECT_NEAR(w.stats().swept_applied_m3, 2e-6, 2e-6 * 1e-6) << solver;
    EXPECT_EQ(w.stats().vertices_moved_last, 5);  // 3 touched + 2 companions
  }
  // Doubly periodic: the four corners form one group and move together.
  SurfaceWall w(m.x, m.t);
  w.find_periodic_companions(0, 0.6, 1e-9);
  w.find_periodic_companions(1, 0.4, 1e-9);
  w.deposit(contact(0, Vec3(0.01, 0.005, 0.0)), 1e-6);
  w.update(0.0, 0);
  const auto d = displacement_of(w);
  const int corners[4] = {0, nx, ny * (nx + 1), ny * (nx + 1) + nx};
  EXPECT_LT(d[0].z(), 0.0);
  for (int c : corners) EXPECT_TRUE(same_bits(d[c], d[0])) << c;
}

TEST(SurfaceWall, ThesisSolverWithCompanionsIsTheThesisProcedure) {
  // Listing D.4 sums companions on the first call; the wall does the same before its solver. With
  // contacts at first corners (closest-point weights exactly (1, 0, 0)) the debris container is
  // known exactly. Visiting every vertex as Listing D.2 does, the wall's final positions equal the
  // literal transcription's bit for bit; visiting only the moved vertices (the default) drops the
  // rounding noise of the flat tetrahedra of unmoved vertices, a relative change ~1e-15 here.
  const int nx = 6, ny = 4;
  const Mesh m = grid(nx, ny, 0.6, 0.4, [](double x, double y) { return 0.02 * x * x + 0.01 * y; });
  SurfaceWallParams full;
  full.thesis.loop_all_vertices = true;
  SurfaceWall w(m.x, m.t, full), local(m.x, m.t);
  w.find_periodic_companions(1, 0.4, 1e-9);
  local.find_periodic_companions(1, 0.4, 1e-9);
  ThesisReference ref(m);
  ref.companions = w.periodic_companions();
  std::vector<Vec3> container(m.x.size(), Vec3::Zero());  // Listing 5.8's debrisContainer
  double total = 0.0;
  Rng rng(5);
  for (int k = 0; k < 40; ++k) {
    const int tri = static_cast<int>(rng.u() * m.t.size());
    const Vec3i& t = m.t[tri];
    const Vec3 n = (m.x[t[1]] - m.x[t[0]]).cross(m.x[t[2]] - m.x[t[0]]).normalized();
    const double q = 1e-5 * (1.0 + rng.u());
    w.deposit(contact(tri, m.x[t[0]], n), q);
    local.deposit(contact(tri, m.x[t[0]], n), q);
    container[t[0]] += -q * n;
    total += q;
  }
  w.update(0.0, 0);
  local.update(0.0, 0);
  const std::vector<Vec3> expected = ref.move(container, total, 15);
  for (size_t i = 0; i < m.x.size(); ++i)
    ASSERT_TRUE(same_bits(w.vertices()[i], Vec3(m.x[i] + expected[i]))) << "vertex " << i;
  EXPECT_EQ(w.last_report().evaluations, ref.calls);
  EXPECT_GE(ref.calls, 2);
  const auto dl = displacement_of(local);
  for (size_t i = 0; i < m.x.size(); ++i)
    EXPECT_LE((dl[i] - expected[i]).norm(), 1e-12 * expected[i].norm()) << i;
  // The full loop visits the whole mesh per call; the local one does not.
  EXPECT_GT(w.stats().triangles_visited_last, local.stats().triangles_visited_last);
}

TEST(SurfaceWall, AnUpdateVisitsOnlyTheTrianglesAroundTheTouchedVertices) {
  // The same single contact on a 20 x 20 and a 250 x 250 plate (125,000 triangles): the number of
  // triangles visited by the update is the same small number, whatever the mesh size.
  for (const std::string solver : {"thesis", "exact"}) {
    int64_t visited[2];
    int k = 0;
    for (int n : {20, 250}) {
      const Mesh m = grid(n, n, 1.0, 1.0);
      SurfaceWallParams p;
      p.solver = solver;
      SurfaceWall w(m.x, m.t, p);
      const int i = n / 2, j = n / 3;
      const double h = 1.0 / n;
      w.deposit(contact(2 * (j * n + i), Vec3((i + 0.7) * h, (j + 0.2) * h, 0.0)), 1e-9);
      w.update(0.0, 0);
      EXPECT_EQ(w.stats().vertices_moved_last, 3);
      visited[k++] = w.stats().triangles_visited_last;
    }
    EXPECT_EQ(visited[0], visited[1]) << solver;
    // thesis: 2 calls x (3 vertices x 6 triangles) + 13 (the triangles around the three vertices)
    // for the signed check; exact: the 13 of its cubic.
    EXPECT_LE(visited[1], 2 * 18 + 13) << solver;
  }
}

TEST(SurfaceWall, CheckpointResumesBitForBit) {
  const Mesh m = grid(10, 10, 1.0, 1.0, [](double x, double y) { return 0.05 * x * y; });
  for (const std::string solver : {"thesis", "exact"}) {
    SurfaceWallParams p;
    p.solver = solver;
    p.update_interval_steps = 3;
    auto run = [&](SurfaceWall& w, int from, int to) {
      Rng rng(100 + from);
      for (int k = from; k < to; ++k) {
        for (int c = 0; c < 4; ++c) {
          const int tri = static_cast<int>(rng.u() * m.t.size());
          const Vec3i& t = m.t[tri];
          const Vec3 pt = (w.vertices()[t[0]] + w.vertices()[t[1]] + w.vertices()[t[2]]) / 3.0;
          w.deposit(contact(tri, pt, Vec3(0.1, 0.0, 1.0).normalized()), 1e-4 * (1.0 + rng.u()));
        }
        w.end_step(k * 1e-3, k);
      }
    };
    SurfaceWall a(m.x, m.t, p);
    a.find_periodic_companions(0, 1.0, 1e-9);
    run(a, 0, 10);  // 10 steps: stops between updates, with debris pending
    ASSERT_GT(a.stats().debris_pending_m3, 0.0);
    StateWriter sw;
    a.save_state(sw);
    SurfaceWall b(m.x, m.t, p);
    b.find_periodic_companions(0, 1.0, 1e-9);
    StateReader sr(sw.data().data(), sw.data().size());
    b.load_state(sr);
    EXPECT_TRUE(sr.at_end());
    run(a, 10, 25);
    run(b, 10, 25);
    for (size_t v = 0; v < m.x.size(); ++v) ASSERT_TRUE(same_bits(a.vertices()[v], b.vertices()[v])) << v;
    StateWriter wa, wb;
    a.save_state(wa);
    b.save_state(wb);
    EXPECT_EQ(wa.data(), wb.data()) << solver;
    // A checkpoint of another scene is refused with a message.
    SurfaceWall other(grid(3, 3, 1.0, 1.0).x, grid(3, 3, 1.0, 1.0).t, p);
    StateReader so(sw.data().data(), sw.data().size());
    EXPECT_THROW(other.load_state(so), std::runtime_error);
  }
}

TEST(SurfaceWall, FieldsAndDepth) {
  const Mesh m = grid(4, 4, 1.0, 1.0);
  SurfaceWallParams p;
  p.solver = "exact";
  SurfaceWall w(m.x, m.t, p);
  w.deposit(contact(12, Vec3(0.55, 0.4, 0.0)), 3e-4);
  w.deposit(contact(13, Vec3(0.6, 0.7, 0.0)), 1e-4);
  w.update(0.0, 0);
  const auto fields = w.surface_fields();
  ASSERT_EQ(fields.size(), 2u);
  EXPECT_EQ(fields[0].name, "debris_m3");
  double sum = 0.0;
  for (double q : fields[0].values) sum += q;
  EXPECT_DOUBLE_EQ(sum, 4e-4);
  EXPECT_EQ(fields[1].name, "depth_m");
  ASSERT_EQ(fields[1].values.size(), m.t.size());
  const auto depth = w.vertex_depth_m();
  const auto d = displacement_of(w);
  for (size_t v = 0; v < depth.size(); ++v) EXPECT_DOUBLE_EQ(depth[v], -d[v].z());
  // World-frame surface follows the pose; body-frame vertices do not.
  Motion mo;
  mo.law = make_translation_law("linear", 0, 0, 2.0, 0.1);
  mo.direction = Vec3::UnitX();
  w.set_motion(mo);
  w.set_time(0.5);
  std::vector<Vec3> sv;
  std::vector<Vec3i> st;
  w.surface(sv, st);
  EXPECT_NEAR(sv[5].x(), w.vertices()[5].x() + 1.0, 1e-15);
  EXPECT_EQ(st.size(), m.t.size());
}

}  // namespace
}  // namespace tw
