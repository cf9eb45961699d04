// The mesh wall in the Simulation: a resting sphere's weight on flat meshes, sliding and rolling on
// a tessellated plane against the analytic plane, moving meshes against moving planes and against
// the static mesh seen from the moving frame, a concave corner, per-triangle fields, checkpoints,
// and STL input.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <map>
#include <memory>
#include <random>

#include "core/contact_laws.h"
#include "core/half_space_wall.h"
#include "core/mesh_wall.h"
#include "core/simulation.h"
#include "core/stl_io.h"
#include "mesh_test_util.h"

using namespace tw;
using twtest::Arrays;
using twtest::flat_square;

namespace {

std::shared_ptr<MeshWall> mesh_wall(const Arrays& a) { return std::make_shared<MeshWall>(a.v, a.t); }
std::shared_ptr<HalfSpaceWall> plane_z0() {
  return std::make_shared<HalfSpaceWall>(std::vector<HalfSpace>{{Vec3(0, 0, 1), 0.0}});
}

SimulationParams params(double tc, double e, double mu, double mu_roll = 0.0) {
  SimulationParams p;
  p.contact.collision_time_s = tc;
  p.contact.restitution = e;
  p.contact.sliding_friction = mu;
  p.contact.rolling_friction = mu_roll;
  p.dt_s = tc / 50;
  return p;
}

}  // namespace

// A sphere dropped onto a flat square meshed as 2 and as 20,000 triangles, over a face centre, an
// edge and a vertex, comes to rest carrying exactly its weight. The contact is soft (overlap at
// rest 4 mm, two triangle sizes of the fine mesh) so the contact spot spans several triangles.
// With restitution 0.5 the oscillation decays by 0.5 per collision time; 80 collision times leave
// 1e-24 of it, so the tolerance 1e-9 tests the contact count and geometry, not the settling.
TEST(MeshWallDynamics, RestingSphereCarriesItsWeight) {
  const double r = 0.05, rho = 1000.0, g = 9.81, e = 0.5;
  const double delta = 0.004;  // overlap at rest: m g / k with k = m (pi^2 + ln^2 e) / tc^2
  const double tc = std::sqrt(delta * (M_PI * M_PI + std::log(e) * std::log(e)) / g);
  for (int n : {1, 100}) {
    const Arrays sq = flat_square(n, 1.0, -0.5, -0.5);
    const double h = 1.0 / n;
    const int c = n / 2;
    const Vec3 spots[3] = {Vec3((c + 2.0 / 3) * h - 0.5, (c + 1.0 / 3) * h - 0.5, 0),  // centroid
                           Vec3((c + 0.5) * h - 0.5, (c + 0.5) * h - 0.5, 0),         // diagonal midpoint
                           Vec3(c * h - 0.5, c * h - 0.5, 0)};                        // vertex
    for (const Vec3& s : spots) {
      Simulation sim(params(tc, e, 0.3));
      sim.add_wall(mesh_wall(sq));
      sim.add_particle(s + Vec3(0, 0, r - 0.5 * delta), r, rho);
      sim.run_until(80 * tc);
      const double weight = sim.particles().mass[0] * g;
      EXPECT_NEAR(-sim.wall_force(0).z() / weight, 1.0, 1e-9) << "n = " << n << " at " << s.transpose();
      EXPECT_NEAR(sim.wall_force(0).head<2>().norm() / weight, 0.0, 1e-9);
      EXPECT_EQ(sim.stats().wall_contacts, 1u);
    }
  }
}

// A sphere launched sliding with spin across a finely tessellated plane (20,000 triangles,
// irregular in-plane vertices) follows the trajectory it follows on the analytic plane: it slides,
// friction turns the slip into rolling, rolling resistance slows it, crossing thousands of edges
// and vertices. Face contacts reproduce the plane's geometry exactly; edge and corner contacts
// differ from it by rounding (1e-17 m in the contact point), so after 1 s the positions agree to
// far better than the 1e-9 m required.
TEST(MeshWallDynamics, SlidingAndRollingFollowTheAnalyticPlane) {
  const Arrays sq = flat_square(100, 2.0, -1.0, -1.0, 0.0, true, 0.3, 5);
  const double r = 0.01, rho = 2500.0, tc = 2e-3;
  auto run = [&](std::shared_ptr<Wall> floor) {
    Simulation sim(params(tc, 0.3, 0.4, 0.05));
    sim.add_wall(floor);
    sim.add_particle(Vec3(-0.3, -0.2, r - 1e-5), r, rho, Vec3(0.6, 0.25, 0));
    sim.particles().omega[0] = Vec3(3.0, -40.0, 15.0);
    sim.run_until(1.0);
    return std::make_pair(sim.particles().position[0], sim.particles().velocity[0]);
  };
  const auto [xm, vm] = run(mesh_wall(sq));
  const auto [xp, vp] = run(plane_z0());
  EXPECT_GT((xp - Vec3(-0.3, -0.2, 0)).head<2>().norm(), 0.2);  // it travelled over many triangles
  EXPECT_LT((xm - xp).norm(), 1e-9);
  EXPECT_LT((vm - vp).norm(), 1e-9);
}

// A sphere on a mesh floor that translates (sine along x) and rotates (about z) follows the same
// path as on an analytic plane with the same motion: the wall's velocity at the contact point
// enters the friction, and the mesh is seen from its moving frame.
TEST(MeshWallDynamics, MovingMeshFollowsTheMovingPlane) {
  const Arrays sq = flat_square(60, 2.0, -1.0, -1.0, 0.0, true, 0.3, 8);
  const double r = 0.01, rho = 2500.0, tc = 2e-3;
  Motion motion;
  motion.direction = Vec3(1, 0, 0);
  motion.law = make_translation_law("sine", 0.05, 2.0, 0.0, 0.0);
  motion.axis = Vec3(0, 0, 1);
  motion.centre = Vec3(0.1, -0.05, 0);
  motion.angular_speed_rad_s = 1.5;
  auto run = [&](std::shared_ptr<Wall> floor) {
    Simulation sim(params(tc, 0.3, 0.5));
    floor->set_motion(motion);
    sim.add_wall(floor);
    sim.add_particle(Vec3(0.3, 0.1, r - 1e-5), r, rho);
    sim.run_until(1.0);
    return std::make_pair(sim.particles().position[0], sim.particles().velocity[0]);
  };
  const auto [xm, vm] = run(mesh_wall(sq));
  const auto [xp, vp] = run(plane_z0());
  EXPECT_GT((xp - Vec3(0.3, 0.1, 0)).head<2>().norm(), 0.05);  // the floor dragged it along
  EXPECT_LT((xm - xp).norm(), 1e-9);
  EXPECT_LT((vm - vp).norm(), 1e-9);
}

// Contact forces on a moving mesh equal those on the same mesh at rest with the sphere's state
// taken into the moving frame (position, velocity relative to the frame's material, angular
// velocity relative to the frame), rotated back: the non-planar mesh (a bumpy surface) makes the
// contacts edge, corner and face contacts in turn. Relative agreement 1e-12 (rounding of the two
// frame changes).
TEST(MeshWallDynamics, MovingMeshEqualsStaticMeshInTheMovingFrame) {
  Arrays m = flat_square(10, 1.0, 0.0, 0.0, 0.0, true, 0.3, 3);
  std::mt19937_64 rng(4);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  for (Vec3& x : m.v) x.z() += 0.03 * u(rng);
  auto moving = std::make_shared<MeshWall>(m.v, m.t);
  MeshWall still(m.v, m.t);
  Motion motion;
  motion.direction = Vec3(1, 2, 0.5).normalized();
  motion.law = make_translation_law("sine", 0.2, 1.5, 0.0, 0.0);
  motion.axis = Vec3(0.3, -0.2, 1).normalized();
  motion.centre = Vec3(0.4, 0.5, 0.1);
  motion.angular_speed_rad_s = 2.0;
  motion.initial_angle_rad = 0.3;
  moving->set_motion(motion);
  ContactParams cp;
  cp.collision_time_s = 1e-3;
  cp.restitution = 0.4;
  cp.sliding_friction = 0.5;
  cp.rolling_friction = 0.1;
  cp.torsion_friction = 0.05;
  const double dt = 2e-5, mass = 0.01, r = 0.05;
  int compared = 0;
  for (int q = 0; q < 400; ++q) {
    const double t = 0.01 * q;
    moving->set_time(t);
    const Pose& P = moving->pose();
    // The sphere in the body frame, and the same state in the world.
    const Vec3 xb(0.1 + 0.8 * u(rng), 0.1 + 0.8 * u(rng), 0.03 + 0.06 * u(rng));
    const Vec3 vb(u(rng) - 0.5, u(rng) - 0.5, u(rng) - 0.5), wb = 20.0 * Vec3(u(rng) - 0.5, u(rng) - 0.5, u(rng) - 0.5);
    const Vec3 x = P.to_world(xb);
    const Vec3 w = P.dir_to_world(wb) + P.angular_velocity;
    const Vec3 v = P.dir_to_world(vb) + P.velocity_at(x);
    std::vector<WallTouch> tw_, ts;
    moving->touches(x, r, tw_);
    still.touches(xb, r, ts);
    ASSERT_EQ(tw_.size(), ts.size());
    for (size_t k = 0; k < tw_.size(); ++k) {
      // The Simulation's wall contact geometry (core/simulation.cpp), in each frame.
      auto force = [&](const WallTouch& c, const Vec3& xi, const Vec3& vi, const Vec3& wi, const Pose* pose) {
        ContactGeometry g;
        g.normal = c.normal;
        g.overlap = c.overlap;
        g.arm_i = r - c.overlap;
        g.arm_partner = 0.0;
        const Vec3 vw = pose ? pose->velocity_at(c.point) : Vec3::Zero();
        g.rel_velocity = vi - g.arm_i * wi.cross(c.normal) - vw;
        g.rel_omega = wi - (pose ? pose->angular_velocity : Vec3::Zero());
        g.eff_mass = mass;
        g.eff_radius = r;
        ContactHistory h;
        h.sliding = Vec3(1e-6, -2e-6, 0.5e-6);  // a loaded spring: history enters too
        if (pose) h.sliding = pose->dir_to_world(h.sliding);
        return evaluate_contact(cp, g, dt, h);
      };
      const ContactResult fw = force(tw_[k], x, v, w, &P);
      const ContactResult fs = force(ts[k], xb, vb, wb, nullptr);
      const double scale = fs.force_i.norm() + 1e-30;
      EXPECT_LT((P.dir_to_body(fw.force_i) - fs.force_i).norm() / scale, 1e-12);
      EXPECT_LT((P.dir_to_body(fw.torque_i) - fs.torque_i).norm() / (fs.torque_i.norm() + r * scale), 1e-12);
      EXPECT_EQ(tw_[k].feature, ts[k].feature);
      ++compared;
    }
  }
  EXPECT_GT(compared, 100);
}

// A sphere pushed into a concave 90 degree corner (floor and wall of one tessellated mesh, gravity
// tilted towards the wall) rests on two contacts, which together carry its weight vector.
TEST(MeshWallDynamics, ConcaveCornerRestsOnTwoContacts) {
  Arrays m = flat_square(20, 1.0);
  const size_t first = m.t.size();
  twtest::append(m, twtest::mapped(flat_square(20, 1.0), [](Vec3 p) { return Vec3(0.0, p.y(), p.x()); }));
  twtest::orient_along(m, first, Vec3(1, 0, 0));
  twtest::merge_close(m);
  const double r = 0.03, tc = 2e-3;
  SimulationParams p = params(tc, 0.3, 0.3);
  p.gravity = Vec3(-4.0, 0.0, -9.0);
  Simulation sim(p);
  sim.add_wall(mesh_wall(m));
  sim.add_particle(Vec3(r + 0.001, 0.51, r + 0.001), r, 1000.0);
  sim.run_until(100 * tc);
  EXPECT_EQ(sim.stats().wall_contacts, 2u);
  const Vec3 weight = sim.particles().mass[0] * p.gravity;
  EXPECT_LT((sim.wall_force(0) - weight).norm() / weight.norm(), 1e-9);
}

// A surface edited into a resting sphere does not push it. The floor under a sphere at rest is
// raised by half the sphere's overlap in one edit, as wear moves a face or uncovers one inside a
// loaded particle: the contact's overlap grows by far more than the sphere's motion explains, and
// the spring takes none of the growth beyond the rule's slack of 1e-6 r per step. So the sphere
// rises by at most twice that slack (it settles on the slack's extra overlap and overshoots once)
// and gains at most 4 m g times it in energy (kinetic + gravitational + elastic); without the rule
// the spring's force jumps by half and lifts it by 1.4e-5 m, 350x the bound. Moving walls, whose
// growth of overlap is their motion, are the other tests here.
TEST(MeshWallDynamics, AnEditIntoARestingSphereDoesNotPushIt) {
  const double r = 0.02, rho = 2500.0, tc = 5e-3;
  const Arrays sq = flat_square(4, 1.0, -0.5, -0.5);
  Simulation sim(params(tc, 0.3, 0.3));
  auto wall = mesh_wall(sq);
  sim.add_wall(wall);
  sim.add_particle(Vec3(0.01, 0.02, r), r, rho);
  sim.run_until(60 * tc);  // at rest: restitution 0.3 per collision time
  const double m = sim.particles().mass[0], g = 9.81;
  const double overlap = r - sim.particles().position[0].z();
  ASSERT_GT(overlap, 1e-6);
  auto energy = [&]() {
    const Vec3 v = sim.particles().velocity[0];
    return 0.5 * m * v.squaredNorm() + m * g * sim.particles().position[0].z() + sim.stats().elastic_energy;
  };
  const double z0 = sim.particles().position[0].z(), e0 = energy();
  std::vector<int> ids;
  std::vector<Vec3> raised;
  for (int v = 0; v < static_cast<int>(sq.v.size()); ++v) {
    ids.push_back(v);
    raised.push_back(sq.v[v] + Vec3(0, 0, 0.5 * overlap));
  }
  wall->mesh().move_vertices(ids, raised);
  double z_max = z0, e_max = e0;
  for (int k = 0; k < 2000; ++k) {
    sim.step();
    z_max = std::max(z_max, sim.particles().position[0].z());
    e_max = std::max(e_max, energy());
  }
  const double slack = 1e-6 * r;
  EXPECT_LE(z_max - z0, 2.0 * slack);
  EXPECT_LE(e_max - e0, 4.0 * m * g * slack);
  EXPECT_EQ(sim.stats().wall_contacts, 1u);
  EXPECT_NEAR(-sim.wall_force(0).z() / (m * g), 1.0, 1e-6);  // it still carries the sphere
}

// The wall's per-triangle fields: one contact per step on the triangle under a resting sphere,
// its normal force summed; checkpoints restore mesh and fields exactly.
TEST(MeshWall, FieldsAndCheckpoint) {
  const Arrays sq = flat_square(4, 1.0);
  auto wall = mesh_wall(sq);
  WallContactRecord rec;
  rec.feature = 5;
  rec.normal_force = 2.5;
  rec.dt = 1e-4;
  for (int k = 0; k < 10; ++k) wall->record_contact(rec);
  const auto f = wall->surface_fields();
  ASSERT_EQ(f.size(), 3u);
  EXPECT_EQ(f[0].name, "contact_count");
  EXPECT_EQ(f[0].values.size(), 32u);
  EXPECT_EQ(f[0].values[5], 10.0);
  EXPECT_DOUBLE_EQ(f[1].values[5], 25.0);
  EXPECT_DOUBLE_EQ(f[2].values[5], 25e-4);
  EXPECT_EQ(f[0].values[4], 0.0);
  rec.feature = 99;
  EXPECT_THROW(wall->record_contact(rec), std::out_of_range);

  // Surface in the world pose: a translated wall's vertices move, its triangles do not change.
  Motion mo;
  mo.direction = Vec3(0, 0, 1);
  mo.law = make_translation_law("linear", 0, 0, 0.5, 0);
  wall->set_motion(mo);
  wall->set_time(2.0);
  std::vector<Vec3> v;
  std::vector<Vec3i> t;
  wall->surface(v, t);
  EXPECT_EQ(t.size(), 32u);
  EXPECT_DOUBLE_EQ(v[0].z(), 1.0);

  StateWriter w;
  wall->save_state(w);
  MeshWall copy(flat_square(1, 1.0).v, flat_square(1, 1.0).t);
  StateReader r(w.data().data(), w.data().size());
  copy.load_state(r);
  EXPECT_TRUE(r.at_end());
  EXPECT_EQ(copy.surface_fields()[1].values, wall->surface_fields()[1].values);
  EXPECT_EQ(copy.mesh().live_triangle_count(), 32);
}

// In a simulation, the triangle under a resting sphere counts one contact per step and sums the
// normal force it carried: at rest, the weight each step (to 1e-9, as the resting-force test).
TEST(MeshWall, FieldsFollowTheSimulation) {
  const Arrays sq = flat_square(10, 1.0);
  const double r = 0.05, g = 9.81, e = 0.5, delta = 0.004;
  const double tc = std::sqrt(delta * (M_PI * M_PI + std::log(e) * std::log(e)) / g);
  Simulation sim(params(tc, e, 0.3));
  auto wall = mesh_wall(sq);
  sim.add_wall(wall);
  sim.add_particle(Vec3(0.571, 0.423, r - 0.5 * delta), r, 1000.0);  // over triangle 2 (4 * 10 + 5)
  sim.run_until(80 * tc);
  wall->reset_fields();
  const int steps = 200;
  sim.run_steps(steps);
  const auto f = wall->surface_fields();
  const double weight = sim.particles().mass[0] * g;
  double count = 0, force = 0, impulse = 0;
  for (size_t t = 0; t < f[0].values.size(); ++t) {
    count += f[0].values[t];
    force += f[1].values[t];
    impulse += f[2].values[t];
  }
  EXPECT_EQ(count, steps);
  EXPECT_EQ(f[0].values[90], steps);  // cell (5, 4), its lower-right triangle (a, b, c)
  EXPECT_NEAR(force / (steps * weight), 1.0, 1e-9);
  EXPECT_NEAR(impulse / (steps * sim.dt() * weight), 1.0, 1e-9);
}

// A simulation with a mesh wall resumes from a checkpoint bit for bit.
TEST(MeshWall, SimulationCheckpointIsExact) {
  const Arrays sq = flat_square(30, 1.0, 0, 0, 0, true, 0.3, 2);
  auto build = [&]() {
    auto sim = std::make_unique<Simulation>(params(2e-3, 0.3, 0.4));
    sim->add_wall(mesh_wall(sq));
    for (int i = 0; i < 20; ++i) sim->add_particle(Vec3(0.1 + 0.04 * i, 0.5, 0.012 + 0.003 * (i % 3)), 0.01, 2500.0, Vec3(0.3, 0.1 * (i % 4), 0));
    return sim;
  };
  auto a = build();
  a->run_steps(300);
  const auto state = a->save_state();
  a->run_steps(300);
  auto b = build();
  b->load_state(state);
  b->run_steps(300);
  for (size_t i = 0; i < a->particles().size(); ++i) {
    EXPECT_EQ(a->particles().position[i], b->particles().position[i]);
    EXPECT_EQ(a->particles().omega[i], b->particles().omega[i]);
  }
}

// Mesh queries run concurrently (one per particle and thread) without shared scratch space, and the
// threads' shares of the force loops follow the cost of each particle (its pairs, its wall list):
// the same bed on a mesh floor gives bit-identical trajectories, wall contact records in the same
// (particle) order and the same per-triangle sums with 1, 2 and 3 threads. The bed's first half
// lies on the floor, so the shares are uneven.
TEST(MeshWall, ResultsDoNotDependOnThreadCount) {
  const Arrays sq = flat_square(40, 0.4, 0, 0, 0, true, 0.3, 6);
  struct Result {
    std::vector<Vec3> position;
    std::vector<int64_t> record_ids;
    std::vector<double> record_forces, force_sum;
  };
  auto run = [&](int threads) {
    SimulationParams p = params(2e-3, 0.3, 0.4, 0.05);
    p.threads = threads;
    Simulation sim(p);
    auto wall = mesh_wall(sq);
    sim.add_wall(wall);
    std::mt19937_64 rng(9);
    std::uniform_real_distribution<double> u(0.0, 1.0);
    for (int i = 0; i < 100; ++i)  // a loose lattice, two layers, random sideways velocities
      sim.add_particle(Vec3(0.06 + 0.025 * (i % 10), 0.06 + 0.025 * ((i / 10) % 5) + 0.1 * (i / 50), 0.0105 + 0.03 * (i / 50)),
                       0.01, 2500.0, Vec3(u(rng) - 0.5, u(rng) - 0.5, 0.0));
    sim.run_steps(600);
    Result r{sim.particles().position, {}, {}, wall->normal_force_sum()};
    for (const WallContactRecord& c : sim.wall_contacts()) {
      r.record_ids.push_back(c.particle_id);
      r.record_forces.push_back(c.normal_force);
    }
    return r;
  };
  const Result a = run(1);
  ASSERT_GT(a.record_ids.size(), 10u);  // the floor carries the first layer
  for (int threads : {2, 3}) {
    const Result b = run(threads);
    ASSERT_EQ(a.position.size(), b.position.size());
    for (size_t i = 0; i < a.position.size(); ++i) EXPECT_EQ(a.position[i], b.position[i]) << threads;
    EXPECT_EQ(a.record_ids, b.record_ids) << threads;
    EXPECT_EQ(a.record_forces, b.record_forces) << threads;
    EXPECT_EQ(a.force_sum, b.force_sum) << threads;
  }
}

// ---------------------------------------------------------------------------------------------
// STL input

namespace {

// A unit cube as 12 STL facets with their own corners; facet 3's winding is reversed but its
// stored normal is right.
std::string cube_ascii(bool break_one = true) {
  const Vec3 P[8] = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}, {0, 0, 1}, {1, 0, 1}, {1, 1, 1}, {0, 1, 1}};
  const int F[12][3] = {{0, 2, 1}, {0, 3, 2}, {4, 5, 6}, {4, 6, 7}, {0, 1, 5}, {0, 5, 4},
                        {1, 2, 6}, {1, 6, 5}, {2, 3, 7}, {2, 7, 6}, {3, 0, 4}, {3, 4, 7}};
  std::string s = "solid cube exported by a test\n";
  for (int f = 0; f < 12; ++f) {
    int a = F[f][0], b = F[f][1], c = F[f][2];
    const Vec3 n = (P[b] - P[a]).cross(P[c] - P[a]).normalized();
    if (break_one && f == 3) std::swap(b, c);
    char buf[512];
    std::snprintf(buf, sizeof buf, "  facet normal %g %g %g\n    outer loop\n", n.x(), n.y(), n.z());
    s += buf;
    for (int k : {a, b, c}) {
      std::snprintf(buf, sizeof buf, "      vertex %.17g %.17g %.17g\n", P[k].x(), P[k].y(), P[k].z());
      s += buf;
    }
    s += "    endloop\n  endfacet\n";
  }
  return s + "endsolid cube\n";
}

std::string to_binary(const StlSurface& s, const char* header) {
  std::string out(80, ' ');
  std::copy(header, header + std::strlen(header), out.begin());
  const uint32_t n = static_cast<uint32_t>(s.triangles.size());
  out.append(reinterpret_cast<const char*>(&n), 4);
  for (const Vec3i& t : s.triangles) {
    const Vec3 nn = (s.vertices[t[1]] - s.vertices[t[0]]).cross(s.vertices[t[2]] - s.vertices[t[0]]).normalized();
    float v[12];
    for (int a = 0; a < 3; ++a) v[a] = float(nn[a]);
    for (int k = 0; k < 3; ++k)
      for (int a = 0; a < 3; ++a) v[3 + 3 * k + a] = float(s.vertices[t[k]][a]);
    out.append(reinterpret_cast<const char*>(v), sizeof v);
    out.append(2, '\0');
  }
  return out;
}

double signed_volume(const StlSurface& s) {
  double v = 0;
  for (const Vec3i& t : s.triangles) v += s.vertices[t[0]].dot(s.vertices[t[1]].cross(s.vertices[t[2]])) / 6.0;
  return v;
}

std::string error_of(const std::string& bytes, const std::string& name) {
  try {
    parse_stl(bytes, name);
  } catch (const std::runtime_error& e) {
    return e.what();
  }
  return "";
}

}  // namespace

TEST(StlInput, AsciiAndBinaryCubesShareVerticesAndFaceOutward) {
  const StlSurface a = parse_stl(cube_ascii(), "cube.stl");
  EXPECT_FALSE(a.binary);
  EXPECT_EQ(a.facets_read, 12u);
  EXPECT_EQ(a.vertices.size(), 8u);
  EXPECT_EQ(a.triangles.size(), 12u);
  EXPECT_EQ(a.flipped, 1u);
  EXPECT_NEAR(signed_volume(a), 1.0, 1e-15);  // closed and outward: the divergence theorem
  // Every edge shared by exactly two triangles in opposite directions (a closed oriented surface).
  std::map<std::pair<int, int>, int> directed;
  for (const Vec3i& t : a.triangles)
    for (int k = 0; k < 3; ++k) ++directed[{t[k], t[(k + 1) % 3]}];
  for (const auto& [e, n] : directed) {
    EXPECT_EQ(n, 1);
    EXPECT_EQ(directed.count({e.second, e.first}), 1u);
  }
  // Binary, with a header that starts with "solid" as some exporters write.
  const StlSurface b = parse_stl(to_binary(a, "solid but binary"), "cube_bin.stl");
  EXPECT_TRUE(b.binary);
  EXPECT_EQ(b.vertices.size(), 8u);
  EXPECT_EQ(b.triangles.size(), 12u);
  EXPECT_NEAR(signed_volume(b), 1.0, 1e-6);
  // Scaled (a file in mm).
  StlOptions mm;
  mm.scale = 1e-3;
  EXPECT_NEAR(signed_volume(parse_stl(cube_ascii(), "cube.stl", mm)), 1e-9, 1e-24);
  // The STL mesh is a working wall: a sphere over the top face touches it once.
  TriangleMesh mesh(a.vertices, a.triangles);
  std::vector<WallTouch> t;
  mesh.touches(Vec3(0.5, 0.5, 1.04), 0.05, t);
  ASSERT_EQ(t.size(), 1u);
  EXPECT_EQ(t[0].normal, Vec3(0, 0, 1));
}

TEST(StlInput, CornersWithinToleranceMergeAndDegenerateFacetsDrop) {
  std::string s = cube_ascii(false);
  // Nudge one corner copy by 1e-9 m (merged by the default tolerance 1e-7 * diagonal) and add a
  // facet whose corners collapse into one vertex, and a repeated facet.
  const size_t p = s.find("vertex 1 1 1");
  ASSERT_NE(p, std::string::npos);
  s.replace(p, 12, "vertex 1.000000001 1 1");
  const std::string extra =
      "  facet normal 0 0 1\n outer loop\n vertex 0 0 0\n vertex 1e-12 0 0\n vertex 0 1 0\n endloop\n endfacet\n"
      "  facet normal 0 0 -1\n outer loop\n vertex 0 0 0\n vertex 1 1 0\n vertex 1 0 0\n endloop\n endfacet\n";
  s.insert(s.rfind("endsolid"), extra);
  const StlSurface a = parse_stl(s, "nudged.stl");
  EXPECT_EQ(a.vertices.size(), 8u);
  EXPECT_EQ(a.triangles.size(), 12u);
  EXPECT_EQ(a.degenerate_dropped, 1u);
  EXPECT_EQ(a.duplicates_dropped, 1u);
}

TEST(StlInput, ErrorsNameTheFileAndWhatIsWrong) {
  const std::string cube = cube_ascii();
  std::string e = error_of(cube.substr(0, cube.size() / 2), "half.stl");
  EXPECT_NE(e.find("half.stl"), std::string::npos) << e;
  std::string bad = cube;
  bad.replace(bad.find("vertex 0 0 0") + 7, 1, "zero");
  e = error_of(bad, "bad.stl");
  EXPECT_NE(e.find("bad.stl: line 4"), std::string::npos) << e;
  EXPECT_NE(e.find("'zero"), std::string::npos) << e;
  const StlSurface a = parse_stl(cube, "cube.stl");
  const std::string bin = to_binary(a, "binary");
  e = error_of(bin.substr(0, bin.size() - 7), "cut.stl");
  EXPECT_NE(e.find("cut.stl"), std::string::npos) << e;
  EXPECT_NE(e.find("bytes"), std::string::npos) << e;
  e = error_of("hello", "tiny.stl");
  EXPECT_NE(e.find("tiny.stl: not an STL file"), std::string::npos) << e;
  try {
    read_stl("/nonexistent/part.stl");
    FAIL();
  } catch (const std::runtime_error& x) {
    EXPECT_NE(std::string(x.what()).find("/nonexistent/part.stl: cannot open"), std::string::npos);
  }
}
