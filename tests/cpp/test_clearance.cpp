// The bounds collapse mode uses to skip intersection tests (tetwall/tet/clearance.h): a pair of
// triangles whose corners all move by less than half its clearance cannot come to intersect, and
// the wall's checks filtered by them decide every move as testing every pair does. The bounds are
// checked against the exact predicates (triangles_intersect) on random configurations, the
// filtered checks against testing every pair, move by move, on a worn block, which must also keep
// its surface embedded (the turn of boundary edges, tetwall/tet/edge_turns.h).
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <random>

#include "tet_test_meshes.h"
#include "tetwall/tet/clearance.h"
#include "tetwall/tet/edge_turns.h"
#include "tetwall/tet/tet_wall.h"
#include "tetwall/tet/validity_checks.h"

namespace tw {
namespace {

using test::BoxMesh;
using test::box_mesh;

Vec3 random_unit(std::mt19937& rng) {
  std::normal_distribution<double> g(0.0, 1.0);
  Vec3 v(g(rng), g(rng), g(rng));
  return v.normalized();
}

// Two triangles over corners 0..5 sharing `shared` corners (0, 1 or 2), corner positions in a unit
// box, the second one's free corners placed near the first one so that many pairs come close.
struct Pair {
  std::vector<Vec3> pts;
  Vec3i h, g;
};

Pair random_pair(std::mt19937& rng, int shared) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  Pair p;
  for (int i = 0; i < 6; ++i) p.pts.push_back(Vec3(u(rng), u(rng), 0.3 * u(rng)));
  p.h = Vec3i(0, 1, 2);
  if (shared == 2) p.g = Vec3i(1, 0, 3);
  else if (shared == 1) p.g = Vec3i(0, 3, 4);
  else p.g = Vec3i(3, 4, 5);
  return p;
}

TEST(Clearance, NoMoveOfLessThanHalfTheClearanceMakesTrianglesIntersect) {
  // For each kind of pair: the bound is 0 when they intersect, and no random displacement of the
  // six corners by less than half the bound makes them intersect. The displacements are taken at
  // 0.49 of the bound, in random directions, so the test probes the bound near its limit.
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  for (int shared = 0; shared <= 2; ++shared) {
    int positive = 0;
    for (int trial = 0; trial < 400; ++trial) {
      Pair p = random_pair(rng, shared);
      const double c = corner_clearance(p.pts, p.h, p.g);
      ASSERT_GE(c, 0.0);
      if (triangles_intersect(p.pts, p.h, p.g)) {
        EXPECT_EQ(c, 0.0) << "shared " << shared << " trial " << trial;
        continue;
      }
      if (!(c > 0.0)) continue;
      ++positive;
      for (int k = 0; k < 40; ++k) {
        std::vector<Vec3> q = p.pts;
        for (Vec3& x : q) x += 0.49 * c * u(rng) * random_unit(rng);
        ASSERT_FALSE(triangles_intersect(q, p.h, p.g)) << "shared " << shared << " trial " << trial << " bound " << c;
      }
    }
    EXPECT_GT(positive, 100) << "shared " << shared << ": the bound is rarely positive";
  }
}

TEST(Clearance, NeighboursOnAFlatSurfaceKeepAClearanceOfTheirSize) {
  // Two right triangles of legs 1 sharing their hypotenuse, and two sharing only a corner, in one
  // plane: far from folding, so the bound must be a fair part of the edge (else the cache would
  // never spare a test on a flat floor).
  const std::vector<Vec3> pts = {Vec3(0, 0, 0), Vec3(1, 0, 0), Vec3(0, 1, 0), Vec3(1, 1, 0), Vec3(-1, 0, 0),
                                 Vec3(0, -1, 0)};
  EXPECT_GT(corner_clearance(pts, Vec3i(0, 1, 2), Vec3i(2, 1, 3)), 0.3);
  EXPECT_GT(corner_clearance(pts, Vec3i(0, 1, 2), Vec3i(0, 4, 5)), 0.3);
  // Folded onto each other (the fourth corner brought onto the first triangle's side): 0.
  const std::vector<Vec3> folded = {Vec3(0, 0, 0), Vec3(1, 0, 0), Vec3(0, 1, 0), Vec3(0.2, 0.2, 0)};
  EXPECT_EQ(corner_clearance(folded, Vec3i(0, 1, 2), Vec3i(1, 0, 3)), 0.0);
}

TEST(EdgeTurns, InteriorAngleOfConvexFlatAndConcaveEdges) {
  // The face (p, q, r) of the solid z <= 0 on x <= 0 (outward +z) and the face across edge pq.
  const Vec3 p(0, 0, 0), q(0, 1, 0), r(-1, 0, 0);
  const double pi = std::numbers::pi;
  EXPECT_NEAR(interior_angle(p, q, r, Vec3(0, 0, -1)), pi / 2, 1e-12);     // a convex corner
  EXPECT_NEAR(interior_angle(p, q, r, Vec3(1, 0, 0)), pi, 1e-12);          // flat
  EXPECT_NEAR(interior_angle(p, q, r, Vec3(0, 0, 1)), 3 * pi / 2, 1e-12);  // a concave corner
  // The tets of a fan from face to face give the same angle: two tets splitting the convex corner.
  EXPECT_NEAR(dihedral_angle(p, q, r, Vec3(-1, 0, -1)) + dihedral_angle(p, q, Vec3(-1, 0, -1), Vec3(0, 0, -1)), pi / 2,
              1e-12);
  // A notch closing past zero exterior angle wraps; a ridge sharpening to nearly zero does not,
  // nor does one passing through zero the other way round.
  bool ambiguous = false;
  EXPECT_TRUE(interior_angle_wraps(2 * pi - 0.01, 0.01, ambiguous));
  EXPECT_FALSE(ambiguous);
  EXPECT_FALSE(interior_angle_wraps(0.3, 0.02, ambiguous));
  EXPECT_TRUE(interior_angle_wraps(0.02, 2 * pi - 0.01, ambiguous));
  EXPECT_FALSE(interior_angle_wraps(pi, pi + 0.1, ambiguous));
  EXPECT_FALSE(ambiguous);
  EXPECT_FALSE(interior_angle_wraps(0.5, 3.0, ambiguous));
  EXPECT_TRUE(ambiguous);  // a change of over pi / 2: the tets are summed instead
}

// A block of 4 mm cubes worn in collapse mode by random debris on random upward faces, `scale`
// elements a face at most: nodes after every update, and the final stats.
struct WornBlock {
  std::vector<std::vector<Vec3>> nodes;
  TetWallStats stats;
};

WornBlock wear_block(bool filtered, double scale, int updates) {
  const double h = 0.004;
  BoxMesh m = box_mesh(6, 6, 4, h);
  TetWallParams p;
  p.mode = TetWallMode::collapse;
  p.collapse_filtered_checks = filtered;
  TetWall w(m.nodes, m.tets, m.faces_on(2, 0), {}, p);
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const double v_el = h * h * h / 6.0;
  WornBlock out;
  for (int update = 0; update < updates; ++update) {
    const TriangleMesh& s = w.exposed_surface();
    std::vector<int> up;
    for (int t = 0; t < s.triangle_slots(); ++t)
      if (s.alive(t) && s.normal(t).z() > 0.3) up.push_back(t);
    if (up.empty()) break;
    for (int k = 0; k < 6; ++k) {
      const int tri = up[static_cast<size_t>(u(rng) * up.size()) % up.size()];
      WallContactRecord r;
      r.wall = 0;
      r.feature = tri;
      r.normal_body = s.normal(tri);
      r.dt = 1e-5;
      w.deposit(r, scale * u(rng) * v_el);
    }
    w.update(update * 1e-3);
    // The whole check, the embedding of the exposed surface included: without the turn check of
    // edge_turns.h the rough block's surface passes through itself at update 41 (a removal exposes
    // a face of tets that had wrapped over their neighbours).
    EXPECT_EQ(w.verify(), "") << "update " << update;
    out.nodes.push_back(w.nodes());
  }
  out.stats = w.stats();
  return out;
}

TEST(Clearance, FilteredChecksDecideEveryMoveAsTestingEveryPairDoes) {
  // The filter of check_move (cached clearances) may skip only pairs that cannot meet, so the wall
  // must end every update bit for bit where testing every pair puts it: on
  // gentle wear (a hundredth of an element a face, where nearly every pair is skipped) and on
  // rough wear (up to 1.5 elements a face: large moves, creases that push faces outward, rejected
  // moves and degenerate removals).
  for (const double scale : {0.01, 1.5}) {
    const WornBlock filtered = wear_block(true, scale, 60), every_pair = wear_block(false, scale, 60);
    ASSERT_EQ(filtered.nodes.size(), every_pair.nodes.size());
    for (size_t u = 0; u < filtered.nodes.size(); ++u)
      ASSERT_TRUE(filtered.nodes[u] == every_pair.nodes[u]) << "scale " << scale << ", update " << u;
    EXPECT_EQ(filtered.stats.collapse_moves, every_pair.stats.collapse_moves);
    EXPECT_EQ(filtered.stats.collapse_rejected_moves, every_pair.stats.collapse_rejected_moves);
    EXPECT_EQ(filtered.stats.removed_volume_m3, every_pair.stats.removed_volume_m3);
    EXPECT_GT(filtered.stats.collapse_moves, 50) << "scale " << scale;
    if (scale > 1.0) {
      EXPECT_GT(filtered.stats.collapse_rejected_moves, 0);  // intersections were found and refused
    }
  }
}

}  // namespace
}  // namespace tw

