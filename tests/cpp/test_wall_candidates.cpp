// Wall candidate lists (core/wall_candidates.h) must change nothing: a scene with every kind of
// wall change that the lists have to notice gives bit-identical particles and walls with the lists
// on and off. The walls: a surface-wall floor that wears (vertices move), a tetrahedral block that
// loses elements, a vibrating end wall, a rotating mesh paddle, and walls no sphere reaches.
#include <gtest/gtest.h>

#include <cmath>
#include <memory>
#include <random>

#include "core/half_space_wall.h"
#include "core/mesh_wall.h"
#include "core/simulation.h"
#include "tet_test_meshes.h"
#include "tetwall/surface/surface_wall.h"
#include "tetwall/tet/tet_wall.h"

using namespace tw;

namespace {

struct Tri {
  std::vector<Vec3> x;
  std::vector<Vec3i> t;
};

// An nx x ny grid of squares (two triangles each) on z = z0, normals +z.
Tri floor_grid(int nx, int ny, double lx, double ly, double x0, double y0, double z0) {
  Tri m;
  for (int j = 0; j <= ny; ++j)
    for (int i = 0; i <= nx; ++i) m.x.emplace_back(x0 + lx * i / nx, y0 + ly * j / ny, z0);
  auto id = [&](int i, int j) { return j * (nx + 1) + i; };
  for (int j = 0; j < ny; ++j)
    for (int i = 0; i < nx; ++i) {
      m.t.emplace_back(id(i, j), id(i + 1, j), id(i + 1, j + 1));
      m.t.emplace_back(id(i, j), id(i + 1, j + 1), id(i, j + 1));
    }
  return m;
}

// The left end wall, x <= 0, vibrating along x (up to 0.4 m/s).
std::shared_ptr<HalfSpaceWall> make_shaker() {
  auto shaker = std::make_shared<HalfSpaceWall>(std::vector<HalfSpace>{{Vec3(1, 0, 0), 0.0}});
  Motion shake;
  shake.law = make_translation_law("sine", 0.003, 20.0, 0, 0);
  shaker->set_motion(shake);
  return shaker;
}

// A vertical paddle (x in [0.09, 0.15], z in [0.002, 0.03] at y = 0.05) turning about the vertical
// axis through (0.12, 0.05) at 8 rad/s: its tips sweep through the bed at 0.24 m/s.
std::shared_ptr<MeshWall> make_paddle() {
  Tri paddle;
  for (int k = 0; k <= 4; ++k)
    for (int i = 0; i <= 6; ++i) paddle.x.emplace_back(0.09 + 0.01 * i, 0.05, 0.002 + 0.007 * k);
  for (int k = 0; k < 4; ++k)
    for (int i = 0; i < 6; ++i) {
      const int a = k * 7 + i;
      paddle.t.emplace_back(a, a + 1, a + 8);
      paddle.t.emplace_back(a, a + 8, a + 7);
    }
  auto spin = std::make_shared<MeshWall>(paddle.x, paddle.t);
  Motion turn;
  turn.centre = Vec3(0.12, 0.05, 0.0);
  turn.axis = Vec3::UnitZ();
  turn.angular_speed_rad_s = 8.0;
  spin->set_motion(turn);
  return spin;
}

SimulationParams params(bool candidates) {
  SimulationParams p;
  p.contact.collision_time_s = 1e-3;
  p.contact.restitution = 0.4;
  p.contact.sliding_friction = 0.4;
  p.contact.rolling_friction = 0.05;
  p.dt_s = 2e-5;
  p.wall_candidates = candidates;
  return p;
}

void expect_same_particles(const Simulation& on, const Simulation& off) {
  const Particles& a = on.particles();
  const Particles& b = off.particles();
  ASSERT_EQ(a.size(), b.size());
  for (size_t i = 0; i < a.size(); ++i) {
    ASSERT_EQ(a.position[i], b.position[i]) << "particle " << i;
    ASSERT_EQ(a.velocity[i], b.velocity[i]) << "particle " << i;
    ASSERT_EQ(a.omega[i], b.omega[i]) << "particle " << i;
  }
}

struct Scene {
  std::unique_ptr<Simulation> sim;
  std::vector<std::shared_ptr<Wall>> walls;
};

Scene build(bool candidates) {
  Scene s;
  s.sim = std::make_unique<Simulation>(params(candidates));
  Simulation& sim = *s.sim;
  sim.set_periodic(1, 0.0, 0.1);

  // 0: the wearing floor (thesis method: vertices move every step).
  const Tri f = floor_grid(24, 10, 0.24, 0.1, 0.0, 0.0, 0.0);
  SurfaceWallParams sp;
  sp.solver = "exact";
  auto floor = std::make_shared<SurfaceWall>(f.x, f.t, sp);
  floor->find_periodic_companions(1, 0.1, 1e-9);
  // 1: a tetrahedral block at the right end that the spheres run into and wear.
  const auto block = test::box_mesh(2, 5, 2, 0.02, Vec3(0.2, 0.0, 0.0));
  auto tet = std::make_shared<TetWall>(block.nodes, block.tets, block.faces_on(2, 0));
  auto shaker = make_shaker();
  auto spin = make_paddle();
  // 4, 5: walls far from every sphere.
  auto far_plane = std::make_shared<HalfSpaceWall>(std::vector<HalfSpace>{{Vec3(0, 0, 1), -1.0}});
  const Tri far_mesh = floor_grid(4, 4, 0.1, 0.1, 0.0, 0.0, 2.0);
  auto far = std::make_shared<MeshWall>(far_mesh.x, far_mesh.t);
  s.walls = {floor, tet, shaker, spin, far_plane, far};
  for (auto& w : s.walls) sim.add_wall(w);
  sim.set_wear_law(make_wear_law("archard", 1e-6, 1.0, 2e4));

  std::mt19937_64 rng(4);
  auto u = [&] { return static_cast<double>(rng() >> 11) * (1.0 / 9007199254740992.0); };
  for (int k = 0; k < 3; ++k)
    for (int j = 0; j < 4; ++j)
      for (int i = 0; i < 16; ++i)
        sim.add_particle(Vec3(0.01 + 0.0125 * i, 0.0125 + 0.025 * j, 0.006 + 0.013 * k + (i % 2) * 0.02 * (k == 2)),
                         0.005, 2500.0, Vec3(1.5 * u() - 0.3, u() - 0.5, -u()));
  return s;
}

}  // namespace

TEST(WallCandidates, ListsChangeNothingBitForBit) {
  {
    Scene on = build(true), off = build(false);
    std::vector<double> load(on.walls.size(), 0.0);  // sum over steps of |force on wall w|
    for (int step = 0; step < 1500; ++step) {
      on.sim->step();
      off.sim->step();
      for (size_t w = 0; w < on.walls.size(); ++w) load[w] += on.sim->wall_force(static_cast<int>(w)).norm();
    }
    expect_same_particles(*on.sim, *off.sim);
    for (size_t w = 0; w < on.walls.size(); ++w) {
      StateWriter sa, sb;
      on.walls[w]->save_state(sa);
      off.walls[w]->save_state(sb);
      EXPECT_EQ(sa.data(), sb.data()) << "wall " << w;
    }
    EXPECT_EQ(on.sim->total_debris(), off.sim->total_debris());
    // The scene exercised what it is meant to: the floor and the block wore, the spheres touched
    // the moving walls, and the lists were rebuilt for wall moves as well as particle moves.
    auto* floor = dynamic_cast<SurfaceWall*>(on.walls[0].get());
    auto* tet = dynamic_cast<TetWall*>(on.walls[1].get());
    EXPECT_GT(floor->stats().updates, 100);
    for (int w : {0, 1, 2, 3}) EXPECT_GT(load[w], 0.0) << "wall " << w;
    for (int w : {4, 5}) EXPECT_EQ(load[w], 0.0) << "wall " << w;
    EXPECT_GT(tet->stats().removed_elements, 0);
    EXPECT_GT(on.sim->wall_candidate_builds(), 1);
    EXPECT_EQ(off.sim->wall_candidate_builds(), 0);
  }
}

// Walls that move into spheres at rest: the lists were built when the paddle and the end wall were
// far from most spheres, and no sphere moves until a wall reaches it, so only the walls' own travel
// (the rotation bound for the paddle, the translation for the end wall) can trigger the rebuilds
// that put them on the lists in time. Missing one lets a wall pass through a sphere.
TEST(WallCandidates, MovingWallsReachSpheresAtRest) {
  // One moving wall per run, so that nothing else sets the spheres moving first.
  auto run = [](bool candidates, bool paddle, double& load, int64_t& builds) {
    Simulation sim(params(candidates));
    sim.add_wall(std::make_shared<HalfSpaceWall>(std::vector<HalfSpace>{{Vec3(0, 0, 1), 0.0}}));
    sim.add_wall(paddle ? std::shared_ptr<Wall>(make_paddle()) : std::shared_ptr<Wall>(make_shaker()));
    // Spheres resting on the floor z = 0, 15 mm apart (no pair contacts). The first column is
    // 1.5 mm from the end wall at rest (it moves 3 mm either way); the paddle starts between two
    // rows, 2.5 mm from their surfaces (beyond r + skin).
    for (int j = 0; j < 6; ++j)
      for (int i = 0; i < 14; ++i) sim.add_particle(Vec3(0.0065 + 0.015 * i, 0.0125 + 0.015 * j, 0.005), 0.005, 2500.0);
    load = 0.0;
    for (int step = 0; step < 3000; ++step) {
      sim.step();
      load += sim.wall_force(1).norm();
    }
    builds = sim.wall_candidate_builds();
    return std::vector<Vec3>(sim.particles().position);
  };
  for (bool paddle : {false, true}) {
    double load_on = 0, load_off = 0;
    int64_t builds_on = 0, builds_off = 0;
    const auto a = run(true, paddle, load_on, builds_on);
    const auto b = run(false, paddle, load_off, builds_off);
    ASSERT_EQ(a.size(), b.size());
    for (size_t i = 0; i < a.size(); ++i) ASSERT_EQ(a[i], b[i]) << (paddle ? "paddle" : "end wall") << ", particle " << i;
    EXPECT_EQ(load_on, load_off);
    EXPECT_GT(load_on, 0.0);  // the wall did reach spheres
    EXPECT_GT(builds_on, 2);
  }
}

// A wall's vertices pushed into spheres at rest, a little at a time and a different vertex at each
// step: the lists bound the surface's travel by the longest path of one vertex since their build
// (TriangleMesh::start_window), so each pushed vertex must bring its own rebuild before it reaches
// its sphere. No gravity: the spheres hover 3 mm above a flat mesh floor until a bump reaches them.
TEST(WallCandidates, VerticesPushedOneAtATimeReachSpheresAtRest) {
  auto run = [](bool candidates, double& load, int64_t& builds) {
    SimulationParams p = params(candidates);
    p.gravity = Vec3::Zero();
    Simulation sim(p);
    const Tri f = floor_grid(8, 8, 0.16, 0.16, 0.0, 0.0, 0.0);
    auto floor = std::make_shared<MeshWall>(f.x, f.t);
    sim.add_wall(floor);
    std::vector<int> under;  // the interior vertex under each sphere
    for (int j = 1; j < 8; j += 2)
      for (int i = 1; i < 8; i += 2) {
        under.push_back(j * 9 + i);
        sim.add_particle(Vec3(0.02 * i, 0.02 * j, 0.008), 0.005, 2500.0);
      }
    load = 0.0;
    for (int step = 0; step < 4000; ++step) {
      const int v = under[step % under.size()];
      floor->mesh().move_vertex(v, floor->mesh().vertex(v) + Vec3(0, 0, 2e-5));  // 5 mm in 4000 steps each
      sim.step();
      load += sim.wall_force(0).norm();
    }
    builds = sim.wall_candidate_builds();
    return std::vector<Vec3>(sim.particles().position);
  };
  double load_on = 0, load_off = 0;
  int64_t builds_on = 0, builds_off = 0;
  const auto a = run(true, load_on, builds_on);
  const auto b = run(false, load_off, builds_off);
  ASSERT_EQ(a.size(), b.size());
  for (size_t i = 0; i < a.size(); ++i) ASSERT_EQ(a[i], b[i]) << "particle " << i;
  EXPECT_EQ(load_on, load_off);
  EXPECT_GT(load_on, 0.0);   // the bumps did reach the spheres
  EXPECT_GT(builds_on, 1);   // by a rebuild the vertices' travel asked for
  EXPECT_EQ(builds_off, 0);
}
