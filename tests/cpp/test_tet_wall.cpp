// The tetrahedral wall: topology kernels on tiny meshes, debris bookkeeping (exact balances),
// removal cascade and carry rule, fragments, holes, collapse mode, checkpoints, extremes.
#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <set>

#include "core/motion.h"
#include "tet_test_meshes.h"
#include "tetwall/tet/tet_mesh.h"
#include "tetwall/tet/tet_wall.h"
#include "tetwall/tet/validity_checks.h"

namespace tw {
namespace {

using test::box_mesh;
using test::BoxMesh;

WallContactRecord record(int tri, const Vec3& normal) {
  WallContactRecord r;
  r.wall = 0;
  r.feature = tri;
  r.normal_body = normal.normalized();
  r.dt = 1e-5;
  return r;
}

// Outward unit normal of an exposed triangle.
Vec3 normal_of(const TetWall& w, int tri) { return w.exposed_surface().normal(tri); }

void deposit_on(TetWall& w, int tri, double q) { w.deposit(record(tri, normal_of(w, tri)), q); }

// Both balances, to `rel` of their scale. Rounding: every term is a compensated sum of at most a
// few million terms, so 1e-12 leaves three orders of magnitude of margin.
void expect_balanced(const TetWall& w, double rel = 1e-12) {
  const TetWallStats s = w.stats();
  const double debris_side =
      s.removed_volume_m3 + s.held_debris_m3 + s.lost_debris_m3 + s.unwearable_debris_m3 + s.fragment_debris_m3;
  EXPECT_NEAR(debris_side, s.total_debris_m3, rel * std::max(s.total_debris_m3, 1e-300))
      << "removed " << s.removed_volume_m3 << " held " << s.held_debris_m3 << " lost " << s.lost_debris_m3;
  EXPECT_NEAR(s.live_volume_m3 + s.removed_volume_m3 + s.fragment_volume_m3, s.initial_volume_m3,
              rel * s.initial_volume_m3);
}

// Removes exactly the tets in `which`: deposits each one's remaining volume on one of its exposed
// faces (so nothing carries), updating between rounds until all are gone.
void remove_exactly(TetWall& w, const std::vector<int>& which, double time = 0.0) {
  for (int round = 0; round < 100; ++round) {
    bool any = false, left = false;
    for (int t : which) {
      if (!w.alive(t)) continue;
      left = true;
      for (int k = 0; k < 4; ++k) {
        const int tri = w.triangle_of(t, k);
        if (tri < 0 || w.nowear_face(t, k)) continue;
        deposit_on(w, tri, w.volume(t) - w.debris(t));
        any = true;
        break;
      }
    }
    if (!left) return;
    ASSERT_TRUE(any) << "none of the remaining tets is exposed";
    w.update(time);
  }
  FAIL() << "tets not removed after 100 rounds";
}

std::vector<int> cube_tets(const BoxMesh& m, int i, int j, int k) {
  std::vector<int> out;
  for (int q = 0; q < 6; ++q) out.push_back(6 * m.cube(i, j, k) + q);
  return out;
}

// --- kernels -----------------------------------------------------------------------------------

TEST(TetMesh, SingleTetVolumeFacesOutward) {
  std::vector<Vec3> x = {Vec3(0, 0, 0), Vec3(1, 0, 0), Vec3(0, 1, 0), Vec3(0, 0, 1)};
  std::vector<Tet> t = {{0, 1, 2, 3}};
  EXPECT_DOUBLE_EQ(tet_volumes(x, t)[0], 1.0 / 6.0);  // exact: det = 1
  const auto adj = tet_face_adjacency(t, 4);
  for (int k = 0; k < 4; ++k) EXPECT_EQ(adj[0][k], -1);
  const BoundaryFaces b = tet_boundary_faces(t, adj);
  ASSERT_EQ(b.faces.size(), 4u);
  const Vec3 c = 0.25 * (x[0] + x[1] + x[2] + x[3]);
  for (size_t f = 0; f < 4; ++f) {
    const Vec3i& tri = b.faces[f];
    const Vec3 a = triangle_area_vector(x[tri[0]], x[tri[1]], x[tri[2]]);
    const Vec3 fc = (x[tri[0]] + x[tri[1]] + x[tri[2]]) / 3.0;
    EXPECT_GT(a.dot(fc - c), 0.0) << "face " << f << " is not wound outward";
    EXPECT_EQ(b.local_face[f], static_cast<int>(f));
  }
}

TEST(TetMesh, BrickAdjacencyBoundaryEdgesComponents) {
  BoxMesh m = box_mesh(2, 2, 1);
  // Orient first (odd permutations are negative in the raw box).
  for (Tet& t : m.tets)
    if (tet_signed_volume(m.nodes[t[0]], m.nodes[t[1]], m.nodes[t[2]], m.nodes[t[3]]) < 0) std::swap(t[2], t[3]);
  ASSERT_EQ(m.tets.size(), 24u);
  double vol = 0;
  for (double v : tet_volumes(m.nodes, m.tets)) {
    EXPECT_NEAR(v, 1.0 / 6.0, 1e-15);
    vol += v;
  }
  EXPECT_NEAR(vol, 4.0, 1e-14);
  const auto adj = tet_face_adjacency(m.tets, static_cast<int>(m.nodes.size()));
  int boundary = 0;
  for (size_t t = 0; t < adj.size(); ++t)
    for (int k = 0; k < 4; ++k) {
      if (adj[t][k] < 0) {
        ++boundary;
        continue;
      }
      // Symmetric, and the shared face has the same three nodes.
      const int nb = adj[t][k];
      int back = -1;
      for (int q = 0; q < 4; ++q)
        if (adj[nb][q] == static_cast<int>(t)) back = q;
      ASSERT_GE(back, 0);
      Vec3i a = tet_face(m.tets[t], k), b = tet_face(m.tets[nb], back);
      std::sort(a.data(), a.data() + 3);
      std::sort(b.data(), b.data() + 3);
      EXPECT_EQ(a, b);
    }
  EXPECT_EQ(boundary, 2 * 2 * (2 * 2 + 2 * 1 + 2 * 1));  // 16 unit squares, two triangles each
  std::vector<std::array<int, 2>> edges;
  std::vector<std::array<int, 6>> te;
  tet_edges(m.tets, static_cast<int>(m.nodes.size()), edges, te);
  // Euler characteristic of a ball: V - E + F - T = 1.
  const int64_t faces = (4 * 24 + boundary) / 2;
  EXPECT_EQ(static_cast<int64_t>(m.nodes.size()) - static_cast<int64_t>(edges.size()) + faces - 24, 1);
  std::vector<int> comp;
  EXPECT_EQ(tet_components(adj, {}, comp), 1);
  // Masking the two x-columns apart: tets of cubes with i = 0 vs i = 1 are separate when the
  // connecting layer is dead -- here just check a mask of one cube gives one component of 6.
  std::vector<uint8_t> live(24, 0);
  for (int q = 0; q < 6; ++q) live[q] = 1;
  EXPECT_EQ(tet_components(adj, live, comp), 1);
  EXPECT_EQ(comp[6], -1);
}

TEST(TetMesh, ExactOrientationAndSoupIntersections) {
  const Vec3 a(0, 0, 0), b(1, 0, 0), c(0, 1, 0), d(0, 0, 1);
  EXPECT_EQ(exact_tet_orientation(a, b, c, d), 1);
  EXPECT_EQ(exact_tet_orientation(a, c, b, d), -1);
  EXPECT_EQ(exact_tet_orientation(a, b, c, Vec3(0.3, 0.3, 0.0)), 0);
  // Two triangles sharing an edge: flat (no intersection) and folded onto each other (intersection).
  std::vector<Vec3> p = {Vec3(0, 0, 0), Vec3(1, 0, 0), Vec3(0, 1, 0), Vec3(1, 1, 0), Vec3(0.2, 0.3, 0)};
  EXPECT_FALSE(triangles_intersect(p, Vec3i(0, 1, 2), Vec3i(1, 3, 2)));
  EXPECT_TRUE(triangles_intersect(p, Vec3i(0, 1, 2), Vec3i(1, 4, 2)));
  // Crossing triangles without shared vertices.
  std::vector<Vec3> q = {Vec3(0, 0, 0), Vec3(1, 0, 0), Vec3(0, 1, 0),
                         Vec3(0.2, 0.2, -1), Vec3(0.2, 0.2, 1), Vec3(0.3, 0.25, 0)};
  std::vector<Vec3i> soup = {Vec3i(0, 1, 2), Vec3i(3, 4, 5)};
  EXPECT_EQ(count_soup_intersections(q, soup, 1), 1);
  q[3] = Vec3(5, 5, -1);
  q[4] = Vec3(5, 5, 1);
  q[5] = Vec3(5.1, 5, 0);
  EXPECT_EQ(count_soup_intersections(q, soup, 1), 0);
}

// --- construction ------------------------------------------------------------------------------

TEST(TetWall, ConstructionOrientsAndRejectsBadInput) {
  BoxMesh m = box_mesh(2, 1, 1);
  TetWall w(m.nodes, m.tets);
  for (int t = 0; t < w.tet_count(); ++t) EXPECT_NEAR(w.volume(t), 1.0 / 6.0, 1e-15);
  EXPECT_EQ(w.verify(), "");
  EXPECT_EQ(w.stats().holes, 0);
  EXPECT_EQ(w.stats().euler_characteristic, 1);

  auto degenerate = m.tets;
  degenerate[0] = {0, 1, 2, m.node(2, 1, 0)};  // four nodes of the bottom plane
  EXPECT_THROW(TetWall(m.nodes, degenerate), std::invalid_argument);
  auto bad_index = m.tets;
  bad_index[3][1] = 999;
  EXPECT_THROW(TetWall(m.nodes, bad_index), std::invalid_argument);
  auto shared3 = m.tets;
  shared3.push_back(m.tets[0]);  // a duplicate tet: its faces are shared by three
  EXPECT_THROW(TetWall(m.nodes, shared3), std::invalid_argument);
  // An anchor face that is interior.
  const Tet& t0 = w.tets()[0];
  for (int k = 0; k < 4; ++k)
    if (w.neighbour(0, k) >= 0) {
      EXPECT_THROW(TetWall(m.nodes, m.tets, {tet_face(t0, k)}), std::invalid_argument);
      break;
    }
  // Two separate parts: fine when both are anchored, an error otherwise.
  BoxMesh two = box_mesh(1, 1, 1);
  BoxMesh other = box_mesh(1, 1, 1, 1.0, Vec3(5, 0, 0));
  const int off = static_cast<int>(two.nodes.size());
  two.nodes.insert(two.nodes.end(), other.nodes.begin(), other.nodes.end());
  for (Tet t : other.tets) {
    for (int& v : t) v += off;
    two.tets.push_back(t);
  }
  EXPECT_THROW(TetWall(two.nodes, two.tets), std::invalid_argument);
  std::vector<Vec3i> bottoms = two.faces_on(2, 0);
  EXPECT_EQ(bottoms.size(), 4u);
  TetWall both(two.nodes, two.tets, bottoms);
  EXPECT_EQ(both.stats().components, 2);
  std::vector<Vec3i> one_bottom(bottoms.begin(), bottoms.begin() + 2);
  EXPECT_THROW(TetWall(two.nodes, two.tets, one_bottom), std::invalid_argument);
}

// --- debris, removal, carry ----------------------------------------------------------------------

TEST(TetWall, SingleTetRemovedWhenDebrisReachesItsVolume) {
  std::vector<Vec3> x = {Vec3(0, 0, 0), Vec3(1, 0, 0), Vec3(0, 1, 0), Vec3(0, 0, 1)};
  TetWall w(x, {{0, 1, 2, 3}});
  const double v = 1.0 / 6.0;
  deposit_on(w, 0, 0.5 * v);
  w.update(0.1);
  EXPECT_TRUE(w.alive(0));
  EXPECT_NEAR(w.stats().held_debris_m3, 0.5 * v, 1e-17);
  deposit_on(w, 1, 0.75 * v);
  w.update(0.2);
  EXPECT_FALSE(w.alive(0));
  const TetWallStats s = w.stats();
  EXPECT_DOUBLE_EQ(s.removed_volume_m3, v);
  // The excess found no material behind (no neighbour): lost.
  EXPECT_NEAR(s.lost_debris_m3, 0.25 * v, 1e-16);
  EXPECT_EQ(s.live_elements, 0);
  EXPECT_EQ(w.exposed_surface().live_triangle_count(), 0);
  EXPECT_EQ(s.components, 0);
  expect_balanced(w);
  EXPECT_EQ(w.verify(), "");
}

TEST(TetWall, ExposedSurfaceUpdatedLocally) {
  BoxMesh m = box_mesh(2, 2, 1);
  TetWall w(m.nodes, m.tets);
  const int before = w.exposed_surface().live_triangle_count();
  EXPECT_EQ(before, 32);
  // Remove one tet with a top face: its exposed triangles go, its neighbours' faces appear.
  int target = -1;
  for (int t = 0; t < w.tet_count() && target < 0; ++t)
    for (int k = 0; k < 4; ++k)
      if (w.triangle_of(t, k) >= 0 && normal_of(w, w.triangle_of(t, k)).z() > 0.99) target = t;
  ASSERT_GE(target, 0);
  int exposed = 0, live_nb = 0;
  for (int k = 0; k < 4; ++k) {
    exposed += w.triangle_of(target, k) >= 0;
    live_nb += w.neighbour(target, k) >= 0;
  }
  remove_exactly(w, {target});
  EXPECT_EQ(w.exposed_surface().live_triangle_count(), before - exposed + live_nb);
  EXPECT_EQ(w.verify(), "");
  expect_balanced(w);
}

TEST(TetWall, ExcessCarriesBehindAlongTheWearDirection) {
  // A column of 10 unit cubes (60 tets, 1/6 each) worn from the top (contact normal +z) with 2.5
  // of debris in one contact: the excess drills down behind the touched face. Nothing may go up
  // or sideways out of the column, nothing is lost (material remains behind), and the removed
  // tets form one face-connected chain from the touched tet downward.
  BoxMesh m = box_mesh(1, 1, 10);
  TetWall w(m.nodes, m.tets, m.faces_on(2, 0));
  int top_tri = -1;
  for (int id = 0; id < w.exposed_surface().triangle_slots() && top_tri < 0; ++id)
    if (w.exposed_surface().alive(id) && normal_of(w, id).z() > 0.99) top_tri = id;
  ASSERT_GE(top_tri, 0);
  const int first = w.face_of_triangle(top_tri) / 4;
  const double q = 2.5;
  w.deposit(record(top_tri, Vec3::UnitZ()), q);
  w.update(1.0);
  const TetWallStats s = w.stats();
  expect_balanced(w);
  EXPECT_EQ(s.lost_debris_m3, 0.0);
  EXPECT_EQ(s.removed_elements, 15);  // floor(2.5 / (1/6)): the held rest is below one tet
  EXPECT_NEAR(s.held_debris_m3, q - 15.0 / 6.0, 1e-13);
  EXPECT_FALSE(w.alive(first));
  auto zc = [&](int t) {
    double z = 0;
    for (int v : w.tets()[t]) z += 0.25 * w.nodes()[v].z();
    return z;
  };
  // Every removed tet except the first has a removed neighbour above it (the front came from there).
  for (int t = 0; t < w.tet_count(); ++t) {
    if (w.alive(t) || t == first) continue;
    bool fed = false;
    for (int k = 0; k < 4; ++k) {
      const int nb = w.neighbour(t, k);
      fed = fed || (nb >= 0 && !w.alive(nb) && zc(nb) > zc(t));
    }
    EXPECT_TRUE(fed) << "removed tet " << t << " was not reached from above";
  }
  // Debris held by live tets sits below the removed ones' lowest point plus one cube.
  double lowest = 1e9;
  for (int t = 0; t < w.tet_count(); ++t)
    if (!w.alive(t)) lowest = std::min(lowest, zc(t));
  for (int t = 0; t < w.tet_count(); ++t)
    if (w.alive(t) && w.debris(t) > 0) {
      EXPECT_LT(zc(t), lowest + 1.0) << "debris went up";
    }
  EXPECT_EQ(w.verify(), "");
}

TEST(TetWall, BreakthroughBooksLostDebris) {
  // A plate one element (one cube) thick: a huge contact debris breaks through; what passes the
  // bottom face found no material.
  BoxMesh m = box_mesh(3, 3, 1);
  const std::vector<Vec3i> rim = m.rim_faces();
  TetWall w(m.nodes, m.tets, rim);
  int tri = -1;
  for (int t : cube_tets(m, 1, 1, 0))
    for (int k = 0; k < 4; ++k)
      if (w.triangle_of(t, k) >= 0 && normal_of(w, w.triangle_of(t, k)).z() > 0.99) tri = w.triangle_of(t, k);
  ASSERT_GE(tri, 0);
  w.deposit(record(tri, Vec3::UnitZ()), 50.0);
  w.update(2.0);
  const TetWallStats s = w.stats();
  expect_balanced(w);
  EXPECT_GT(s.lost_debris_m3, 40.0);
  EXPECT_LE(s.removed_volume_m3, 9.0);
  EXPECT_EQ(w.verify(), "");
}

TEST(TetWall, NowearAndStaleFeatures) {
  BoxMesh m = box_mesh(1, 1, 1);
  TetWall w(m.nodes, m.tets, m.faces_on(2, 0), m.faces_on(2, 1));
  int top = -1, side = -1;
  for (int id = 0; id < w.exposed_surface().triangle_slots(); ++id) {
    if (!w.exposed_surface().alive(id)) continue;
    const Vec3 n = normal_of(w, id);
    if (n.z() > 0.99) top = id;
    if (std::abs(n.x()) > 0.99) side = id;
  }
  ASSERT_GE(top, 0);
  ASSERT_GE(side, 0);
  deposit_on(w, top, 10.0);  // nowear: booked as unwearable, nothing removed
  w.update(0.0);
  EXPECT_EQ(w.stats().unwearable_debris_m3, 10.0);
  EXPECT_EQ(w.stats().removed_elements, 0);
  w.deposit(record(12345, Vec3::UnitZ()), 1.0);  // no such triangle
  EXPECT_EQ(w.stats().stale_features, 1);
  EXPECT_EQ(w.stats().lost_debris_m3, 1.0);
  deposit_on(w, side, 0.1);
  expect_balanced(w);
}

TEST(TetWall, UpdateIntervalAccumulates) {
  BoxMesh m = box_mesh(1, 1, 2);
  TetWallParams p;
  p.update_interval_steps = 3;
  TetWall w(m.nodes, m.tets, m.faces_on(2, 0), {}, p);
  int top = -1;
  for (int id = 0; id < w.exposed_surface().triangle_slots() && top < 0; ++id)
    if (normal_of(w, id).z() > 0.99) top = id;
  const int owner = w.face_of_triangle(top) / 4;
  deposit_on(w, top, 1.0);  // > volume 1/6
  w.end_step(1e-5, 1);
  w.end_step(2e-5, 2);
  EXPECT_TRUE(w.alive(owner));
  w.end_step(3e-5, 3);
  EXPECT_FALSE(w.alive(owner));
  EXPECT_EQ(w.stats().updates, 1);
  expect_balanced(w);
}

// Randomized stress: random contacts (random live triangle, normal within 60 degrees of the
// face's, amounts from 1e-6 to 3 element volumes, occasionally 50), random update intervals; after
// every update both balances hold to 1e-12 and the incremental topology matches a rebuild.
TEST(TetWall, RandomizedStressKeepsBothBalances) {
  for (int seed : {1, 3, 4}) {
    BoxMesh m = box_mesh(4, 4, 3, 0.01);
    TetWallParams p;
    if (seed >= 4) p.mode = TetWallMode::collapse;  // the same balances hold in collapse mode
    TetWall w(m.nodes, m.tets, seed == 3 ? std::vector<Vec3i>{} : m.faces_on(2, 0), {}, p);
    std::mt19937_64 rng(seed);
    std::uniform_real_distribution<double> U(0.0, 1.0);
    const double v = 1e-6 / 6.0;
    double t = 0;
    for (int upd = 0; upd < 400 && w.stats().live_elements > 0; ++upd) {
      const int n_dep = 1 + static_cast<int>(U(rng) * 20);
      for (int d = 0; d < n_dep; ++d) {
        const TriangleMesh& s = w.exposed_surface();
        int id = -1;
        for (int tries = 0; tries < 100 && id < 0; ++tries) {
          const int c = static_cast<int>(U(rng) * s.triangle_slots());
          if (c < s.triangle_slots() && s.alive(c)) id = c;
        }
        if (id < 0) continue;
        Vec3 n = s.normal(id) + 0.8 * Vec3(U(rng) - 0.5, U(rng) - 0.5, U(rng) - 0.5);
        if (n.dot(s.normal(id)) <= 0.5 * n.norm()) n = s.normal(id);
        const double q = (U(rng) < 0.02) ? 50 * v : v * std::pow(10.0, -6.0 + 6.5 * U(rng));
        w.deposit(record(id, n), q);
      }
      t += 1e-3;
      w.update(t);
      expect_balanced(w);
      if (upd % 10 == 0) {
        ASSERT_EQ(w.verify(false), "") << "seed " << seed << " update " << upd;
      }
    }
    EXPECT_EQ(w.verify(), "");
    EXPECT_GT(w.stats().removed_elements, 20);
  }
}

// --- fragments and holes ---------------------------------------------------------------------------

TEST(TetWall, CutColumnDropsTheTopAsAFragment) {
  BoxMesh m = box_mesh(1, 1, 3);
  TetWall w(m.nodes, m.tets, m.faces_on(2, 0));
  remove_exactly(w, cube_tets(m, 0, 0, 1), 5.0);
  const TetWallStats s = w.stats();
  ASSERT_EQ(w.fragments().size(), 1u);
  const TetFragmentEvent& f = w.fragments()[0];
  EXPECT_NEAR(f.volume_m3, 1.0, 1e-14);
  EXPECT_EQ(f.elements, 6);
  EXPECT_NEAR((f.centroid - Vec3(0.5, 0.5, 2.5)).norm(), 0.0, 1e-12);
  EXPECT_EQ(f.time_s, 5.0);
  EXPECT_NEAR(s.fragment_volume_m3, 1.0, 1e-14);
  EXPECT_EQ(s.live_elements, 6);
  EXPECT_EQ(s.components, 1);
  for (int t : cube_tets(m, 0, 0, 0)) EXPECT_TRUE(w.alive(t));
  expect_balanced(w);
  EXPECT_EQ(w.verify(), "");
}

TEST(TetWall, WithoutAnchorTheLargerPartStays) {
  // 1 x 1 x 5 column, no anchor faces: cutting cube 1 leaves 1 cube below and 3 above.
  BoxMesh m = box_mesh(1, 1, 5);
  TetWall w(m.nodes, m.tets);
  remove_exactly(w, cube_tets(m, 0, 0, 1));
  ASSERT_EQ(w.fragments().size(), 1u);
  EXPECT_NEAR(w.fragments()[0].volume_m3, 1.0, 1e-14);
  EXPECT_NEAR(w.fragments()[0].centroid.z(), 0.5, 1e-12);
  for (int k = 2; k < 5; ++k)
    for (int t : cube_tets(m, 0, 0, k)) EXPECT_TRUE(w.alive(t));
  expect_balanced(w);
  EXPECT_EQ(w.verify(), "");
}

TEST(TetWall, ThroughHoleReportedWhereItOpens) {
  // 3 x 3 x 1 plate held at its rim; removing the centre cube punches one hole through it.
  BoxMesh m = box_mesh(3, 3, 1);
  const std::vector<Vec3i> rim = m.rim_faces();
  TetWall w(m.nodes, m.tets, rim);
  EXPECT_EQ(w.stats().holes, 0);
  remove_exactly(w, cube_tets(m, 1, 1, 0), 7.0);
  const TetWallStats s = w.stats();
  EXPECT_EQ(s.holes, 1);
  EXPECT_EQ(s.components, 1);
  EXPECT_EQ(s.euler_characteristic, 0);  // a solid torus
  ASSERT_EQ(w.hole_events().size(), 1u);
  const TetHoleEvent& h = w.hole_events()[0];
  EXPECT_EQ(h.time_s, 7.0);
  EXPECT_EQ(h.holes_after, 1);
  EXPECT_EQ(h.through, 1);   // the removed cube has the top and the bottom face
  // Inside the centre cube.
  for (int d = 0; d < 2; ++d) {
    EXPECT_GT(h.position[d], 1.0);
    EXPECT_LT(h.position[d], 2.0);
  }
  EXPECT_TRUE(w.fragments().empty());
  EXPECT_EQ(w.verify(), "");
}

TEST(TetWall, TunnelUnderTheWornFaceIsNoThroughHole) {
  // 5 x 3 x 3 plate held at its rim. A channel of removed cubes in the middle layer, opened to the
  // top at both ends, leaves a bridge of material over it: b1 = 1, but the removed space touches
  // only the top face, so the event is a tunnel. Removing the cube under one end then opens the
  // space to the bottom face as well: a hole through the plate.
  BoxMesh m = box_mesh(5, 3, 3);
  TetWall w(m.nodes, m.tets, m.rim_faces());
  std::vector<int> channel;
  for (auto [i, k] : {std::pair{1, 2}, {1, 1}, {2, 1}, {3, 1}, {3, 2}})
    for (int t : cube_tets(m, i, 1, k)) channel.push_back(t);
  remove_exactly(w, channel, 1.0);
  ASSERT_EQ(w.stats().holes, 1);
  const size_t tunnels = w.hole_events().size();
  ASSERT_GE(tunnels, 1u);
  for (const TetHoleEvent& h : w.hole_events()) EXPECT_EQ(h.through, 0) << "hole " << h.number;
  remove_exactly(w, cube_tets(m, 1, 1, 0), 2.0);
  EXPECT_EQ(w.stats().holes, 2);
  ASSERT_GT(w.hole_events().size(), tunnels);
  EXPECT_EQ(w.hole_events().back().through, 1);
  EXPECT_EQ(w.hole_events().back().time_s, 2.0);
  EXPECT_EQ(w.verify(), "");
}

// Removes the U-shaped channel of cubes (1, 1, 2), (1, 1, 1), (2, 1, 1), (3, 1, 1), (3, 1, 2) (cube(i, j,
// k) gives a cube's tets) under the bridge (2, 1, 2): one new loop, and every hole event a tunnel.
template <class CubeTets>
void expect_tunnel_under_a_bridge(TetWall& w, CubeTets cube, double time) {
  std::vector<int> channel;
  for (auto [i, k] : {std::pair{1, 2}, {1, 1}, {2, 1}, {3, 1}, {3, 2}})
    for (int t : cube(i, 1, k)) channel.push_back(t);
  remove_exactly(w, channel, time);
  ASSERT_EQ(w.stats().holes, 1);
  ASSERT_FALSE(w.hole_events().empty());
  for (const TetHoleEvent& h : w.hole_events()) EXPECT_EQ(h.through, 0) << "hole " << h.number;
  EXPECT_EQ(w.verify(), "");
}

TEST(TetWall, ATunnelJoinedToALongGrooveIsStillATunnel) {
  // 14 x 3 x 3 block. A groove along the top edge (cubes (i, 0, 2), every i) runs out at both ends,
  // so its removed space meets the end faces x = 0 and x = 14, which face opposite ways (as the two
  // ends of a mill's worn layer do once it spans half the circumference). A tunnel then opens under
  // a bridge next to the groove, near x = 2: face-connected to the groove, but only the removed
  // space near the new loop (kThroughSearchElements element sizes) says whether it goes through.
  BoxMesh m = box_mesh(14, 3, 3);
  TetWall w(m.nodes, m.tets);
  std::vector<int> groove;
  for (int i = 0; i < 14; ++i)
    for (int t : cube_tets(m, i, 0, 2)) groove.push_back(t);
  remove_exactly(w, groove, 1.0);
  ASSERT_EQ(w.stats().holes, 0);
  expect_tunnel_under_a_bridge(w, [&](int i, int j, int k) { return cube_tets(m, i, j, k); }, 2.0);
}

TEST(TetWall, FacingFlanksOfASlotAreOneSide) {
  // 7 x 3 x 4 block with a slot 3 cubes wide cut into its top layer (cubes (2..4, j, 3) not
  // meshed): two bars with flanks at x = 2 (facing +x) and x = 5 (facing -x), 180 degrees apart
  // but facing each other across the slot, as neighbouring lifters do on a liner. Notches into
  // both bars' flanks joined through the slot's floor to a tunnel under a bridge there: the removed
  // space meets both flanks and the floor, all on the worn side: a tunnel, not a hole through.
  BoxMesh full = box_mesh(7, 3, 4);
  std::vector<Tet> tets;
  std::vector<int> index(full.tets.size(), -1);
  for (int k = 0; k < 4; ++k)
    for (int j = 0; j < 3; ++j)
      for (int i = 0; i < 7; ++i) {
        if (k == 3 && i >= 2 && i <= 4) continue;
        for (int t : cube_tets(full, i, j, k)) {
          index[t] = static_cast<int>(tets.size());
          tets.push_back(full.tets[t]);
        }
      }
  TetWall w(full.nodes, tets);
  auto cube = [&](int i, int j, int k) {
    std::vector<int> out;
    for (int t : cube_tets(full, i, j, k)) out.push_back(index[t]);
    return out;
  };
  std::vector<int> notches;
  for (auto [i, k] : {std::pair{1, 3}, {1, 2}, {5, 3}, {5, 2}})
    for (int t : cube(i, 1, k)) notches.push_back(t);
  remove_exactly(w, notches, 1.0);
  ASSERT_EQ(w.stats().holes, 0);
  // The channel one cube further along x than the helper's: (2..4, 1, 1) under the bridge (3, 1, 2).
  expect_tunnel_under_a_bridge(w, [&](int i, int j, int k) { return cube(i + 1, j, k); }, 2.0);
}

TEST(TetWall, ChannelAlongThePeriodIsATunnel) {
  // 5 x 3 x 3 block, a slice of a solid periodic in y (its faces at y = 0 and y = 3 are translates).
  // A channel of removed cubes through the middle from y = 0 to y = 3 is a loop of the mesh, and
  // its removed space meets the two end faces, which face opposite ways: read as the wall's sides
  // it is a hole through. Marked as periodic cut faces they are no side of the real wall, and the
  // channel is a tunnel along the period.
  for (bool periodic : {false, true}) {
    BoxMesh m = box_mesh(5, 3, 3);
    TetWall w(m.nodes, m.tets);
    if (periodic) {
      // 2 x (5 x 3) cubes x 2 triangles on the two end faces
      EXPECT_EQ(w.mark_periodic_cut_faces(Vec3(0, 3, 0), 1e-9), 60);
      EXPECT_EQ(w.mark_periodic_cut_faces(Vec3(0, 3, 0), 1e-9), 0) << "marked once";
      int tri = 0;
      for (int t : cube_tets(m, 2, 0, 1))
        for (int k = 0; k < 4; ++k) tri += w.periodic_cut_face(t, k);
      EXPECT_EQ(tri, 2);
    }
    std::vector<int> channel;
    for (int j = 0; j < 3; ++j)
      for (int t : cube_tets(m, 2, j, 1)) channel.push_back(t);
    remove_exactly(w, channel, 1.0);
    ASSERT_EQ(w.stats().holes, 1);
    ASSERT_FALSE(w.hole_events().empty());
    EXPECT_EQ(w.hole_events().back().through, periodic ? 0 : 1) << (periodic ? "marked" : "unmarked");
    EXPECT_EQ(w.verify(), "");
  }
  BoxMesh m = box_mesh(2, 2, 2);
  TetWall w(m.nodes, m.tets);
  EXPECT_THROW(w.mark_periodic_cut_faces(Vec3(0, 0, 0), 1e-9), std::invalid_argument);
  EXPECT_EQ(w.mark_periodic_cut_faces(Vec3(0, 2.5, 0), 1e-9), 0) << "no face has a translate there";
}

// A 4 x 3 x 3 block of unit cubes, one period (y in [0, 3]) of a slab periodic in y, anchored
// at z = 0, its end faces joined (or left cut).
struct JoinedBlock {
  explicit JoinedBlock(bool joined = true) {
    if (joined) paired = w.join_periodic_ends(Vec3(0, 3, 0), 1e-9);
  }
  BoxMesh m = box_mesh(4, 3, 3);
  TetWall w{m.nodes, m.tets, m.faces_on(2, 0)};
  int paired = 0;
  // The face slot of cube (i, j, k)'s exposed face facing +z (-1: none).
  int top_face_slot(int i, int j, int k) const {
    for (int t : cube_tets(m, i, j, k))
      for (int f = 0; f < 4; ++f)
        if (w.triangle_of(t, f) >= 0 && normal_of(w, w.triangle_of(t, f)).z() > 0.99) return 4 * t + f;
    return -1;
  }
};

std::vector<WallTouch> touches_of(const TetWall& w, const Vec3& x, double r) {
  std::vector<WallTouch> out;
  w.touches(x, r, out);
  return out;
}

TEST(TetWall, JoinedEndsAreNoSurface) {
  JoinedBlock b;
  BoxMesh m = box_mesh(4, 3, 3);
  TetWall cut(m.nodes, m.tets, m.faces_on(2, 0));
  EXPECT_EQ(b.paired, 2 * (4 * 3) * 2);   // two ends of 4 x 3 cubes, 2 triangles each
  EXPECT_TRUE(b.w.periodic_ends_joined());
  EXPECT_EQ(b.w.periodic_cut_faces(), b.paired);
  EXPECT_EQ(cut.exposed_surface().live_triangle_count() - b.w.exposed_surface().live_triangle_count(), b.paired);
  EXPECT_EQ(b.w.verify(), "");
  // On the flat top, one contact of the right depth wherever the sphere is, on the seam too: the
  // image's edge at the seam is covered by the face on this side (no double force at the seam).
  for (double y : {0.0, 1e-9, 0.001, 0.2, 1.5, 2.8, 2.999, 3.0 - 1e-12})
    for (double x : {1.3, 2.0}) {   // x = 2: on the cubes' shared edge too
      const auto t = touches_of(b.w, Vec3(x, y, 3.45), 0.5);
      ASSERT_EQ(t.size(), 1u) << "y = " << y << " x = " << x;
      EXPECT_NEAR(t[0].overlap, 0.05, 1e-12);
      EXPECT_NEAR(t[0].normal.z(), 1.0, 1e-12);
    }
  // Past the side x = 4, along the seam: one contact on the side face.
  const auto side = touches_of(b.w, Vec3(4.3, 0.0, 1.5), 0.5);
  ASSERT_EQ(side.size(), 1u);
  EXPECT_NEAR(side[0].overlap, 0.2, 1e-12);
  // A convex edge crossing the seam (the top edge at x = 4): one contact, along the edge normal.
  const auto edge = touches_of(b.w, Vec3(4.2, 0.0, 3.2), 0.5);
  ASSERT_EQ(edge.size(), 1u);
  EXPECT_NEAR(edge[0].overlap, 0.5 - std::sqrt(0.08), 1e-12);
  EXPECT_THROW(b.w.join_periodic_ends(Vec3(0, 3, 0), 1e-9), std::logic_error);
  TetWallParams collapse;
  collapse.mode = TetWallMode::collapse;
  TetWall c(m.nodes, m.tets, m.faces_on(2, 0), {}, collapse);
  EXPECT_THROW(c.join_periodic_ends(Vec3(0, 3, 0), 1e-9), std::invalid_argument);
}

TEST(TetWall, APitAtOneEndHasItsSideAcrossTheSeam) {
  // The top cube at the low end goes. Its side towards y < 0 is the high end's cube, across the
  // seam: that cube's end face is now exposed, and a sphere in the pit near y = 0 touches it (as
  // an image one period down). Cut ends leave the pit open to y < 0.
  for (bool joined : {true, false}) {
    JoinedBlock b(joined);
    const BoxMesh& m = b.m;
    TetWall& w = b.w;
    remove_exactly(w, cube_tets(m, 1, 0, 2), 1.0);
    EXPECT_EQ(w.verify(), "");
    int exposed_ends = 0;
    for (int t : cube_tets(m, 1, 2, 2))
      for (int k = 0; k < 4; ++k) exposed_ends += w.periodic_cut_face(t, k) && w.triangle_of(t, k) >= 0;
    EXPECT_EQ(exposed_ends, joined ? 2 : 0);   // cut ends are not marked here: 0 either way
    const auto t = touches_of(w, Vec3(1.5, 0.3, 2.5), 0.4);
    if (!joined) {
      EXPECT_TRUE(t.empty());
      continue;
    }
    ASSERT_EQ(t.size(), 1u);
    EXPECT_NEAR(t[0].overlap, 0.1, 1e-12);
    EXPECT_NEAR(t[0].normal.y(), 1.0, 1e-12);
    EXPECT_NEAR(t[0].point.y(), 0.0, 1e-12) << "the image's face, one period down";
    // The whole pit: floor, the two sides in x, the side in +y and the image's side, one each.
    EXPECT_EQ(touches_of(w, Vec3(1.5, 0.5, 2.5), 0.55).size(), 5u);
    // A sphere that straddles the seam above the intact top at x = 3 still has one contact.
    EXPECT_EQ(touches_of(w, Vec3(3.5, 0.0, 3.45), 0.5).size(), 1u);
  }
}

TEST(TetWall, CarryCrossesJoinedEnds) {
  // Debris driven along -y at the low end: with joined ends its excess wears into the high end's
  // cubes across the seam; with cut ends it finds no material behind (lost).
  for (bool joined : {true, false}) {
    JoinedBlock b(joined);
    TetWall& w = b.w;
    const int top = b.top_face_slot(1, 0, 2);
    ASSERT_GE(top, 0);
    const int tri = w.triangle_of(top / 4, top % 4);
    // Wear direction -y; 0.8 of debris: the column of three tets along -y in that cube (0.5),
    // then on across the seam (the period is 3 cubes: far more would wear round it back here).
    w.deposit(record(tri, Vec3::UnitY()), 0.8);
    w.update(1.0);
    expect_balanced(w);
    EXPECT_EQ(w.verify(), "");
    int across = 0;
    for (int t : cube_tets(b.m, 1, 2, 2)) across += !w.alive(t);
    const TetWallStats s = w.stats();
    if (joined) {
      EXPECT_EQ(s.lost_debris_m3, 0.0);
      EXPECT_GT(across, 0) << "the front crossed the seam";
    } else {
      EXPECT_GT(s.lost_debris_m3, 0.5);   // what passed the first tet
      EXPECT_EQ(across, 0);
    }
  }
}

TEST(TetWall, ExtrapolatedDebrisOfAGoneFacePassesTheSeam) {
  // A service-life jump books debris on a face whose element went (the top cube at the low end):
  // it passes through the removed tets along its inward direction, -y here, and with joined ends
  // on across the seam onto the high end's cube; with cut ends it finds no material (lost).
  for (bool joined : {true, false}) {
    JoinedBlock b(joined);
    const BoxMesh& m = b.m;
    TetWall& w = b.w;
    const int slot = b.top_face_slot(1, 0, 2);   // before its element goes
    ASSERT_GE(slot, 0);
    remove_exactly(w, cube_tets(m, 1, 0, 2), 1.0);
    const double lost0 = w.stats().lost_debris_m3, held0 = w.stats().held_debris_m3;
    std::vector<double> q(4 * m.tets.size(), 0.0);
    std::vector<Vec3> inward(q.size(), Vec3::Zero());
    q[slot] = 0.05;   // a third of a tet: nothing is removed
    inward[slot] = Vec3(0, -1, 0);
    w.extrapolate(q, inward, 2.0);
    const TetWallStats s = w.stats();
    double across = 0.0;
    for (int t : cube_tets(m, 1, 2, 2)) across += w.debris(t);
    if (joined) {
      EXPECT_EQ(s.lost_debris_m3, lost0);
      EXPECT_NEAR(s.held_debris_m3 - held0, 0.05, 1e-15);
      EXPECT_NEAR(across, 0.05, 1e-15) << "booked on the high end's cube, across the seam";
    } else {
      EXPECT_NEAR(s.lost_debris_m3 - lost0, 0.05, 1e-15);
      EXPECT_EQ(across, 0.0);
    }
    expect_balanced(w);
    EXPECT_EQ(w.verify(), "");
  }
}

TEST(TetWall, JoinedEndsCheckpointBitExactAndMatched) {
  JoinedBlock a;
  std::mt19937_64 g(3);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  auto wear = [&](TetWall& w, std::mt19937_64& rng, int n) {
    std::uniform_real_distribution<double> v(0.0, 1.0);
    for (int i = 0; i < n; ++i) {
      std::vector<WallTouch> t;
      const Vec3 c(0.5 + 3.0 * v(rng), 3.0 * v(rng), 3.3);   // across the seam too
      w.touches(c, 0.5, t);
      for (const WallTouch& x : t) {
        WallContactRecord r = record(static_cast<int>(x.feature), x.normal);
        r.point_body = x.point;
        w.deposit(r, 0.05 * v(rng));
      }
      w.update(i);
    }
  };
  wear(a.w, g, 60);
  StateWriter sw;
  a.w.save_state(sw);
  JoinedBlock b;
  StateReader sr(sw.data().data(), sw.data().size());
  b.w.load_state(sr);
  std::mt19937_64 g2 = g;
  wear(a.w, g, 60);
  wear(b.w, g2, 60);
  StateWriter wa, wb;
  a.w.save_state(wa);
  b.w.save_state(wb);
  EXPECT_EQ(wa.data(), wb.data());
  EXPECT_EQ(b.w.verify(), "");
  expect_balanced(b.w);
  EXPECT_GT(b.w.stats().removed_elements, 0);
  BoxMesh m = box_mesh(4, 3, 3);
  TetWall cut(m.nodes, m.tets, m.faces_on(2, 0));
  StateReader again(sw.data().data(), sw.data().size());
  EXPECT_THROW(cut.load_state(again), std::runtime_error) << "a joined wall's checkpoint in a cut wall";
}

// b0 and b1 of the union of the live tets by GF(2) ranks of the boundary maps (independent of the
// wall's incremental count): b0 = V - rank d1, b1 = E - rank d1 - rank d2.
std::pair<int, int> betti01(const TetWall& w) {
  std::vector<std::array<int, 2>> edges;
  std::vector<std::array<int, 3>> faces;
  std::set<int> verts;
  for (int t = 0; t < w.tet_count(); ++t) {
    if (!w.alive(t)) continue;
    const Tet& e = w.tets()[t];
    for (int v : e) verts.insert(v);
    for (const auto& le : kTetEdge) edges.push_back({std::min(e[le[0]], e[le[1]]), std::max(e[le[0]], e[le[1]])});
    for (int k = 0; k < 4; ++k) {
      Vec3i f = tet_face(e, k);
      std::array<int, 3> a{f[0], f[1], f[2]};
      std::sort(a.begin(), a.end());
      faces.push_back(a);
    }
  }
  std::sort(edges.begin(), edges.end());
  edges.erase(std::unique(edges.begin(), edges.end()), edges.end());
  std::sort(faces.begin(), faces.end());
  faces.erase(std::unique(faces.begin(), faces.end()), faces.end());
  std::vector<int> vid(w.node_count(), -1);
  int nv = 0;
  for (int v : verts) vid[v] = nv++;
  auto rank = [](std::vector<std::vector<uint64_t>> rows) {
    int r = 0;
    const size_t words = rows.empty() ? 0 : rows[0].size();
    for (size_t col = 0; col < 64 * words; ++col) {
      const size_t wd = col / 64;
      const uint64_t bit = uint64_t(1) << (col % 64);
      size_t piv = r;
      while (piv < rows.size() && !(rows[piv][wd] & bit)) ++piv;
      if (piv == rows.size()) continue;
      std::swap(rows[r], rows[piv]);
      for (size_t i = 0; i < rows.size(); ++i)
        if (i != static_cast<size_t>(r) && (rows[i][wd] & bit))
          for (size_t q = 0; q < words; ++q) rows[i][q] ^= rows[r][q];
      ++r;
    }
    return r;
  };
  auto edge_id = [&](int a, int b) {
    const std::array<int, 2> k{std::min(a, b), std::max(a, b)};
    return static_cast<int>(std::lower_bound(edges.begin(), edges.end(), k) - edges.begin());
  };
  std::vector<std::vector<uint64_t>> d1(edges.size(), std::vector<uint64_t>((nv + 63) / 64 + 1, 0));
  for (size_t i = 0; i < edges.size(); ++i)
    for (int v : edges[i]) d1[i][vid[v] / 64] ^= uint64_t(1) << (vid[v] % 64);
  std::vector<std::vector<uint64_t>> d2(faces.size(), std::vector<uint64_t>((edges.size() + 63) / 64 + 1, 0));
  for (size_t i = 0; i < faces.size(); ++i) {
    const auto& f = faces[i];
    for (int e : {edge_id(f[0], f[1]), edge_id(f[1], f[2]), edge_id(f[0], f[2])}) d2[i][e / 64] ^= uint64_t(1) << (e % 64);
  }
  const int r1 = rank(d1), r2 = rank(d2);
  return {nv - r1, static_cast<int>(edges.size()) - r1 - r2};
}

// Random wear of a rim-held plate two cubes thick: after every update the wall's hole count equals
// b1 of the live solid computed by linear algebra, and its parts through shared nodes equal b0.
// (This is what caught the first design, which split pinches apart and reported false holes where
// pits wrapped around surface edges.)
TEST(TetWall, HolesAreTheFirstBettiNumberOfTheSolid) {
  int seeds_with_holes = 0;
  for (int seed : {11, 12, 13, 14}) {
    BoxMesh m = box_mesh(4, 4, 2);
    const std::vector<Vec3i> rim = m.rim_faces();
    TetWall w(m.nodes, m.tets, rim);
    std::mt19937_64 rng(seed);
    std::uniform_real_distribution<double> U(0.0, 1.0);
    int max_holes = 0;
    for (int upd = 0; upd < 60 && w.stats().live_elements > 0; ++upd) {
      const TriangleMesh& s = w.exposed_surface();
      for (int d = 0; d < 3; ++d) {
        int id = -1;
        for (int tries = 0; tries < 200 && id < 0; ++tries) {
          const int c = static_cast<int>(U(rng) * s.triangle_slots());
          if (c < s.triangle_slots() && s.alive(c) && normal_of(w, c).z() > 0.5) id = c;  // from above
        }
        if (id >= 0) w.deposit(record(id, Vec3(U(rng) - 0.5, U(rng) - 0.5, 1.0)), (0.5 + U(rng)) / 6.0);
      }
      w.update(upd);
      const auto [b0, b1] = betti01(w);
      const TetWallStats st = w.stats();
      ASSERT_EQ(st.holes, b1) << "seed " << seed << " update " << upd;
      ASSERT_EQ(w.verify(false), "");
      max_holes = std::max(max_holes, b1);
      (void)b0;
    }
    seeds_with_holes += max_holes > 0;
  }
  EXPECT_GE(seeds_with_holes, 2) << "holes rarely opened: the test would not see false ones";
}

TEST(TetWall, PinchIsNoHole) {
  // 2 x 2 x 1 plate anchored at its bottom: removing the diagonal cubes (0,0) and (1,1) leaves
  // two cubes that meet only along the vertical edge x = y = 1. That pinch is split: two
  // components, no hole (a naive Euler count of the solid would report one).
  BoxMesh m = box_mesh(2, 2, 1);
  TetWall w(m.nodes, m.tets, m.faces_on(2, 0));
  auto a = cube_tets(m, 0, 0, 0), b = cube_tets(m, 1, 1, 0);
  a.insert(a.end(), b.begin(), b.end());
  remove_exactly(w, a);
  const TetWallStats s = w.stats();
  EXPECT_EQ(s.components, 2);
  EXPECT_EQ(s.holes, 0);
  EXPECT_TRUE(w.hole_events().empty());
  EXPECT_TRUE(w.fragments().empty());
  EXPECT_EQ(w.verify(), "");
}

TEST(TetWall, LosingTheLastAnchorDropsEverything) {
  BoxMesh m = box_mesh(1, 1, 2);
  // Anchor only on one bottom triangle: removing its tet leaves nothing anchored.
  std::vector<Vec3i> bottom = m.faces_on(2, 0);
  TetWall w(m.nodes, m.tets, {bottom[0]});
  int anchored = -1;
  for (int t = 0; t < w.tet_count(); ++t)
    if (w.anchored(t)) anchored = t;
  ASSERT_GE(anchored, 0);
  remove_exactly(w, {anchored});
  EXPECT_EQ(w.stats().live_elements, 0);
  ASSERT_EQ(w.fragments().size(), 1u);
  EXPECT_NEAR(w.fragments()[0].volume_m3, 2.0 - 1.0 / 6.0, 1e-14);
  expect_balanced(w);
}

// --- collapse mode ---------------------------------------------------------------------------------

// A probe contact that wears the surface where a sphere at `centre` touches it, as the simulation
// would: the touched triangle and the contact normal come from the contact geometry.
double probe(TetWall& w, const Vec3& centre, double r, double q) {
  std::vector<WallTouch> touches;
  w.touches(centre, r, touches);
  if (touches.empty()) return 0.0;
  for (const WallTouch& c : touches) w.deposit(record(static_cast<int>(c.feature), c.normal), q / touches.size());
  return q;
}

TEST(TetWall, CollapseMatchesDebrisAndRemovalMode) {
  // The same contacts on the same block in both modes. The probe is a sphere that follows the
  // surface down (its centre is lowered until it touches). Collapse mode with moves at every
  // update (collapse_move_fraction 0) removes what it receives (to rounding, plus at most one
  // degenerate tet's remaining volume as debt); removal mode lags by what its tets hold. Both must
  // agree within one element volume (docs/validation.md). With deferred moves (a fraction f > 0)
  // collapse mode also holds debris: after an update that was not cut short (by its sub-iteration
  // cap or a rejected move) every face holds less than f of its element (they would all have moved
  // otherwise), so a tet's four faces hold less than 4 f of it (checked at the end).
  for (double fraction : {0.0, 0.25}) {
    BoxMesh m = box_mesh(4, 4, 3, 0.01);
    TetWallParams pc;
    pc.mode = TetWallMode::collapse;
    pc.collapse_move_fraction = fraction;
    TetWall wr(m.nodes, m.tets, m.faces_on(2, 0));
    TetWall wc(m.nodes, m.tets, m.faces_on(2, 0), {}, pc);
    const double v_el = 1e-6 / 6.0;
    const double r = 0.006;
    double given_r = 0, given_c = 0;
    for (int step = 0; step < 290; ++step) {
      for (TetWall* w : {&wr, &wc}) {
        // Lower the probe from above until it overlaps the surface by 1e-4 m.
        double z = 0.03 + r;
        std::vector<WallTouch> t;
        for (; z > -0.01; z -= 1e-4) {
          t.clear();
          w->touches(Vec3(0.02, 0.02, z), r, t);
          if (!t.empty()) break;
        }
        const double q = 0.1 * v_el;
        (w == &wr ? given_r : given_c) += probe(*w, Vec3(0.02, 0.02, z), r, q);
        w->update(step * 1e-3);
        expect_balanced(*w);
      }
    }
    // (plus rounding of the total, as in the balance)
    const double rounding = 1e-12 * wc.stats().total_debris_m3;
    for (int t = 0; t < wc.tet_count(); ++t) {
      if (wc.alive(t)) {
        EXPECT_LT(wc.pending_debris(t), 4 * fraction * wc.original_volume(t) + rounding) << "tet " << t;
      }
    }
    const TetWallStats sr = wr.stats(), sc = wc.stats();
    EXPECT_NEAR(sr.total_debris_m3, given_r, 1e-12 * given_r);
    EXPECT_NEAR(sc.total_debris_m3, given_c, 1e-12 * given_c);
    EXPECT_GT(sc.collapse_moves, 0);
    // The difference is what each mode holds (both balances are exact): removal mode holds at most
    // one element volume in partly worn tets here, reached when the total is a whole number of
    // elements; collapse mode with moves at every update holds none, and with deferred moves what
    // its faces hold (below 4 f of each tet, checked above: sub-iterations stop once no face is
    // ripe).
    SCOPED_TRACE(fraction);
    EXPECT_LE(sr.held_debris_m3, v_el * (1 + 1e-9));
    if (fraction == 0.0) {
      EXPECT_NEAR(sc.removed_volume_m3, sr.removed_volume_m3, v_el * (1 + 1e-9));
    }
    // Nothing found "no material" (the block is three elements deep).
    EXPECT_EQ(sc.lost_debris_m3, 0.0);
    EXPECT_EQ(sr.lost_debris_m3, 0.0);
    if (fraction == 0.0) {
      // Moves at every update turn the debris into removed volume as it arrives, except where a
      // move would wrap the tets around an edge of the pit over each other (edge_turns.h): those
      // faces' debris waits in their tets, as in removal mode, so collapse holds less than one
      // element (removal may hold up to one).
      EXPECT_LT(sc.total_debris_m3 - sc.removed_volume_m3, v_el);
      EXPECT_GE(sc.removed_volume_m3, sr.removed_volume_m3 - 1e-12 * sc.total_debris_m3);
    } else {
      EXPECT_GT(sc.held_debris_m3, 0.0);  // the lag exists: no test that cannot fail
    }
    EXPECT_GT(sc.degenerate_removed, 0);
    EXPECT_EQ(wc.verify(), "");
    EXPECT_EQ(wr.verify(), "");
    // Every live tet is still positively oriented (exact predicate).
    for (int t = 0; t < wc.tet_count(); ++t) {
      if (!wc.alive(t)) continue;
      const Tet& e = wc.tets()[t];
      EXPECT_EQ(exact_tet_orientation(wc.nodes()[e[0]], wc.nodes()[e[1]], wc.nodes()[e[2]], wc.nodes()[e[3]]), 1);
    }
  }
}

// A probe that follows the surface down wears a rim-held plate two elements thick in collapse mode
// until it breaks through, then keeps wearing the hole's rim. Checked at every update: both
// balances exact, the guard's window quantities (removed, lost) never negative; every few
// updates the topology recomputed from scratch (Euler terms, parts, cavities, holes) agrees with
// the kept one. At the end: a hole is open, hole numbers run 1, 2, ... in opening order, every
// closing names an opened hole, and holes = openings - closings.
TEST(TetWall, CollapseMovesNoNodeMoreThanAQuarterElementPerUpdate) {
  // Ten element volumes of debris on one top face of a block of 1 cm cubes: its share of the
  // exposed area asks its nodes for about half an element in one update, and the degenerating tets
  // under it would let the sub-iterations take them further. No node may move more than a quarter
  // of its element size, cbrt(6 V0) = h for these tets, per update; what cannot move waits or wears
  // by removal, and the balance stays exact. Over a few updates the debris is worked off.
  const double h = 0.01;
  BoxMesh m = box_mesh(4, 4, 3, h);
  TetWallParams p;
  p.mode = TetWallMode::collapse;
  TetWall w(m.nodes, m.tets, m.faces_on(2, 0), {}, p);
  int top = -1;
  for (int t = 0; t < w.tet_count() && top < 0; ++t)
    for (int k = 0; k < 4 && top < 0; ++k) {
      if (w.triangle_of(t, k) < 0) continue;
      const Vec3i f = tet_face(m.tets[t], k);
      const Vec3 c = (m.nodes[f[0]] + m.nodes[f[1]] + m.nodes[f[2]]) / 3.0;
      if (std::abs(c.z() - 3 * h) < 1e-9 && std::abs(c.x() - 2 * h) < h && std::abs(c.y() - 2 * h) < h) top = w.triangle_of(t, k);
    }
  ASSERT_GE(top, 0);
  deposit_on(w, top, 10.0 * h * h * h / 6.0);
  double largest = 0.0;
  for (int update = 0; update < 6; ++update) {
    const std::vector<Vec3> before = w.nodes();
    w.update(update * 1e-3);
    expect_balanced(w);
    for (size_t v = 0; v < before.size(); ++v) {
      const double moved = (w.nodes()[v] - before[v]).norm();
      largest = std::max(largest, moved);
      EXPECT_LE(moved, 0.25 * h * (1.0 + 1e-9)) << "node " << v << " in update " << update;
    }
  }
  EXPECT_GT(largest, 0.2 * h);  // the bound was reached, not skirted
  EXPECT_GT(w.stats().removed_volume_m3, 5.0 * h * h * h / 6.0);
}

// The top face of a block of 1 cm cubes whose centroid lies nearest (x, y).
int top_face_near(const TetWall& w, const BoxMesh& m, double x, double y, double z_top) {
  int best = -1;
  double d_best = 1e300;
  for (int t = 0; t < w.tet_count(); ++t)
    for (int k = 0; k < 4; ++k) {
      if (w.triangle_of(t, k) < 0) continue;
      const Vec3i f = tet_face(m.tets[t], k);
      const Vec3 c = (m.nodes[f[0]] + m.nodes[f[1]] + m.nodes[f[2]]) / 3.0;
      if (std::abs(c.z() - z_top) > 1e-9) continue;
      const double d = std::hypot(c.x() - x, c.y() - y);
      if (d < d_best) d_best = d, best = w.triangle_of(t, k);
    }
  return best;
}

TEST(TetWall, CollapseDoesNotMoveTheRoundingResidueOfAMatchedMove) {
  // A move matches its debris to rounding and leaves a residue of about 1e-16 of it pending, which
  // no node move can realise (tet volumes are known to about 1e-16 of themselves). Updates with no
  // new debris must not move again: on the earlier code each of them made a move of that residue,
  // with a full validity check. At f = 0 too: the residue is below kResolvableFraction.
  const double h = 0.01;
  BoxMesh m = box_mesh(4, 4, 3, h);
  for (double fraction : {0.0, 1e-3}) {
    TetWallParams p;
    p.mode = TetWallMode::collapse;
    p.collapse_move_fraction = fraction;
    TetWall w(m.nodes, m.tets, m.faces_on(2, 0), {}, p);
    const int top = top_face_near(w, m, 2 * h, 2 * h, 3 * h);
    ASSERT_GE(top, 0);
    deposit_on(w, top, 0.1 * h * h * h / 6.0);
    w.update(0.0);
    const int64_t moves = w.stats().collapse_moves;
    EXPECT_GE(moves, 1);
    for (int update = 1; update <= 10; ++update) w.update(update * 1e-3);
    EXPECT_EQ(w.stats().collapse_moves, moves) << "f = " << fraction;
    expect_balanced(w);
    EXPECT_LT(w.stats().held_debris_m3, 1e-9 * h * h * h / 6.0);
  }
}

TEST(TetWall, CollapseBreaksThroughAPlateAndNumbersItsHoles) {
  const double h = 0.005;
  BoxMesh m = box_mesh(6, 6, 2, h);
  TetWallParams pc;
  pc.mode = TetWallMode::collapse;
  TetWall w(m.nodes, m.tets, m.rim_faces(), {}, pc);
  const double v_el = h * h * h / 6.0, r = 0.006;
  const Vec3 centre(3 * h, 3 * h, 0.0);
  TetWallStats prev = w.stats();
  int64_t step_of_hole = -1;
  double removed_at_hole = 0.0;
  for (int step = 0; step < 1500 && (step_of_hole < 0 || step < step_of_hole + 300); ++step) {
    // Lower the probe from above until it overlaps the surface; past the hole it rests on the rim.
    double z = 2 * h + r + 1e-3;
    std::vector<WallTouch> t;
    for (; z > -r; z -= 1e-4) {
      t.clear();
      w.touches(Vec3(centre.x(), centre.y(), z), r, t);
      if (!t.empty()) break;
    }
    probe(w, Vec3(centre.x(), centre.y(), z), r, 0.2 * v_el);
    w.update(step * 1e-3);
    const TetWallStats s = w.stats();
    expect_balanced(w);
    ASSERT_GE(s.removed_volume_m3 - prev.removed_volume_m3, -1e-15 * s.total_debris_m3) << "step " << step;
    ASSERT_GE(s.lost_debris_m3 - prev.lost_debris_m3, 0.0) << "step " << step;
    ASSERT_GE(s.holes, 0) << "step " << step;
    if (step % 25 == 0) {
      ASSERT_EQ(w.verify(false), "") << "step " << step;
    }
    if (step_of_hole < 0 && s.holes > 0) {
      step_of_hole = step;
      removed_at_hole = s.removed_volume_m3;
    }
    prev = s;
  }
  ASSERT_GE(step_of_hole, 0) << "no hole within 1500 updates";
  const TetWallStats s = w.stats();
  EXPECT_GE(s.holes, 1);
  EXPECT_GT(s.removed_volume_m3, removed_at_hole);  // the hole's rim keeps wearing
  EXPECT_GT(s.collapse_moves, 0);
  EXPECT_EQ(w.verify(), "");
  const auto& opened = w.hole_events();
  ASSERT_FALSE(opened.empty());
  for (size_t i = 0; i < opened.size(); ++i) EXPECT_EQ(opened[i].number, static_cast<int>(i + 1));
  for (const TetHoleEvent& c : w.hole_closings()) {
    EXPECT_GE(c.number, 1);
    EXPECT_LE(c.number, static_cast<int>(opened.size()));
  }
  EXPECT_EQ(s.holes, static_cast<int64_t>(opened.size() - w.hole_closings().size()));
}

// --- checkpoints and motion ----------------------------------------------------------------------

TEST(TetWall, SaveLoadIsBitExact) {
  for (TetWallMode mode : {TetWallMode::remove, TetWallMode::collapse}) {
    BoxMesh m = box_mesh(3, 3, 2, 0.01);
    TetWallParams p;
    p.mode = mode;
    TetWall a(m.nodes, m.tets, m.faces_on(2, 0), {}, p);
    std::mt19937_64 rng(7);
    std::uniform_real_distribution<double> U(0.0, 1.0);
    auto run = [&](TetWall& w, std::mt19937_64& g, int n) {
      std::uniform_real_distribution<double> u(0.0, 1.0);
      for (int i = 0; i < n; ++i) {
        const Vec3 c(0.005 + 0.02 * u(g), 0.005 + 0.02 * u(g), 0.022);
        probe(w, c, 0.004, 2e-7 * u(g));
        w.update(i * 1e-3);
      }
    };
    run(a, rng, 40);
    StateWriter sw;
    a.save_state(sw);
    TetWall b(m.nodes, m.tets, m.faces_on(2, 0), {}, p);
    StateReader sr(sw.data().data(), sw.data().size());
    b.load_state(sr);
    EXPECT_TRUE(sr.at_end());
    std::mt19937_64 rng2 = rng;
    run(a, rng, 40);
    run(b, rng2, 40);
    StateWriter wa, wb;
    a.save_state(wa);
    b.save_state(wb);
    EXPECT_EQ(wa.data(), wb.data());
    EXPECT_EQ(b.verify(), "");
  }
}

TEST(TetWall, ContactsFollowThePrescribedMotion) {
  BoxMesh m = box_mesh(2, 2, 1);
  TetWall w(m.nodes, m.tets);
  Motion mo;
  mo.direction = Vec3::UnitX();
  mo.law = make_translation_law("linear", 0, 0, 2.0, 1.0);
  w.set_motion(mo);
  w.set_time(0.5);  // translated by +1 m along x
  std::vector<WallTouch> t;
  w.touches(Vec3(2.0, 1.0, 1.05), 0.1, t);  // above body point (1, 1)
  ASSERT_EQ(t.size(), 1u);
  EXPECT_NEAR((t[0].point - Vec3(2.0, 1.0, 1.0)).norm(), 0.0, 1e-12);
  EXPECT_NEAR(t[0].normal.z(), 1.0, 1e-12);
  EXPECT_NEAR(t[0].overlap, 0.05, 1e-12);
  t.clear();
  w.touches(Vec3(1.0 - 1.5, 1.0, 1.05), 0.1, t);  // beyond the translated block
  EXPECT_TRUE(t.empty());
  // Output is in the world frame.
  std::vector<Vec3> v;
  std::vector<Eigen::Vector3i> tri;
  w.surface(v, tri);
  double xmin = 1e9;
  for (const Vec3& p : v) xmin = std::min(xmin, p.x());
  EXPECT_NEAR(xmin, 1.0, 1e-12);
}

// --- extremes ------------------------------------------------------------------------------------

TEST(TetWall, ExtremesStayFiniteAndConservative) {
  // A sliver (min dihedral below 1 degree) glued under a regular tet; a contact 1e6 element
  // volumes in one update; a wall one element thick.
  std::vector<Vec3> x = {Vec3(0, 0, 0), Vec3(1, 0, 0), Vec3(0.5, 0.87, 0), Vec3(0.5, 0.29, 0.8),
                         Vec3(0.5, 0.29, -0.005)};
  std::vector<Tet> t = {{0, 1, 2, 3}, {0, 2, 1, 4}};
  TetWall s(x, t);
  EXPECT_EQ(s.verify(), "");
  int top = -1;
  for (int k = 0; k < 4; ++k)
    if (s.triangle_of(0, k) >= 0) top = s.triangle_of(0, k);
  deposit_on(s, top, 1e6 * s.volume(0));
  s.update(0.0);
  expect_balanced(s);
  EXPECT_EQ(s.stats().live_elements, 0);

  BoxMesh m = box_mesh(10, 10, 1, 0.01);  // one element thick
  TetWall w(m.nodes, m.tets);
  const double v = 1e-6 / 6.0;
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> U(0.0, 1.0);
  for (int i = 0; i < 30; ++i) {
    probe(w, Vec3(0.1 * U(rng), 0.1 * U(rng), 0.0105), 0.001, 300 * v * U(rng));  // hundreds per update
    w.update(i);
    expect_balanced(w);
    const TetWallStats st = w.stats();
    ASSERT_TRUE(std::isfinite(st.held_debris_m3) && std::isfinite(st.removed_volume_m3));
  }
  EXPECT_EQ(w.verify(), "");
}

}  // namespace
}  // namespace tw

