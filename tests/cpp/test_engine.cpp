// The engine against conservation laws and analytic mechanics: energy without damping, momentum in
// a periodic box, sticking and sliding on an incline, a pile's weight on the floor, determinism.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "core/half_space_wall.h"
#include "core/simulation.h"

using namespace tw;

namespace {

std::shared_ptr<HalfSpaceWall> floor_plane(double z = 0.0) {
  return std::make_shared<HalfSpaceWall>(std::vector<HalfSpace>{{Vec3(0, 0, 1), z}});  // solid z <= z0
}

// A gas of spheres in a fully periodic box with random velocities.
Simulation periodic_gas(double e, double mu, int n_side, uint64_t seed, double dt_fraction = 50) {
  SimulationParams p;
  p.gravity = Vec3::Zero();
  p.contact.collision_time_s = 1e-3;
  p.contact.restitution = e;
  p.contact.sliding_friction = mu;
  p.dt_s = 1e-3 / dt_fraction;
  Simulation sim(p);
  const double r = 0.01, spacing = 0.025, L = n_side * spacing;
  for (int a = 0; a < 3; ++a) sim.set_periodic(a, 0.0, L);
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-1, 1);
  for (int i = 0; i < n_side; ++i)
    for (int j = 0; j < n_side; ++j)
      for (int k = 0; k < n_side; ++k) {
        const size_t q = sim.add_particle(Vec3((i + 0.5) * spacing, (j + 0.5) * spacing, (k + 0.5) * spacing), r,
                                          1000.0, Vec3(u(rng), u(rng), u(rng)));
        sim.particles().omega[q] = Vec3(u(rng), u(rng), u(rng)) * 50.0;
      }
  return sim;
}

double total_energy(const Simulation& sim) {
  const auto s = sim.stats();
  return s.kinetic_energy + s.potential_energy + s.elastic_energy;
}

}  // namespace

// Without damping or friction the linear spring is conservative. Velocity Verlet keeps a shadow
// energy; the true energy error of one collision is of order (pi dt / tc)^2 of that collision's
// energy, without drift. At tc/1000 and 512 spheres that bounds the total to well under 1e-6.
TEST(Conservation, EnergyWithoutDampingOver1e5Steps) {
  Simulation sim = periodic_gas(1.0, 0.0, 8, 7, 1000);
  sim.step();
  const double e0 = total_energy(sim);
  size_t collisions = 0;
  for (int s = 0; s < 100000; ++s) {
    sim.step();
    collisions += sim.stats().particle_contacts > 0;
  }
  EXPECT_GT(collisions, 1000u);  // the gas really collides
  EXPECT_NEAR(total_energy(sim), e0, 1e-6 * e0);
}

// Pair forces are equal and opposite, so momentum is conserved to rounding, also with damping and
// friction and across the periodic boundaries (relative to the sum of |momentum|).
TEST(Conservation, MomentumInPeriodicBox) {
  Simulation sim = periodic_gas(0.5, 0.5, 6, 3);
  auto momentum = [&] {
    Vec3 m = Vec3::Zero();
    double scale = 0;
    for (size_t i = 0; i < sim.particles().size(); ++i) {
      m += sim.particles().mass[i] * sim.particles().velocity[i];
      scale += sim.particles().mass[i] * sim.particles().velocity[i].norm();
    }
    return std::pair{m, scale};
  };
  const auto [m0, scale] = momentum();
  sim.run_steps(20000);
  EXPECT_GT(sim.neighbors_builds(), 1);
  EXPECT_LT((momentum().first - m0).norm(), 1e-12 * scale);
}

namespace {
// A sphere on a floor under gravity tilted by theta (an incline), with its rolling held by rolling
// resistance stronger than sliding friction so it behaves as a sliding block.
double incline_velocity_gain(double theta, double mu, double mu_roll, double& accel, double* height = nullptr) {
  const double g = 9.81;
  SimulationParams p;
  p.gravity = Vec3(g * std::sin(theta), 0, -g * std::cos(theta));
  p.contact.collision_time_s = 1e-3;
  p.contact.restitution = 0.3;
  p.contact.sliding_friction = mu;
  p.contact.rolling_friction = mu_roll;
  p.dt_s = 2e-5;
  Simulation sim(p);
  sim.add_wall(floor_plane());
  const double r = 0.01;
  sim.add_particle(Vec3(0, 0, r), r, 1000.0);  // just touching
  sim.run_until(0.1);  // the landing transient dies out
  const double v0 = sim.particles().velocity[0].x(), t0 = sim.time();
  sim.run_until(0.3);
  accel = (sim.particles().velocity[0].x() - v0) / (sim.time() - t0);
  if (height) *height = sim.particles().position[0].z();
  return sim.particles().velocity[0].x();
}
}  // namespace

TEST(Friction, SticksBelowAngleOfFriction) {
  const double mu = 0.5;
  double a;
  incline_velocity_gain(std::atan(0.8 * mu), mu, 2 * mu, a);
  // Stuck: the spring holds it, the acceleration is zero to the precision of the measurement
  // (velocity differences of 1e-12 m/s over 0.2 s).
  EXPECT_NEAR(a, 0.0, 1e-9);
}

TEST(Friction, SlidesAboveWithCoulombAcceleration) {
  const double mu = 0.5, g = 9.81;
  for (double ratio : {1.5, 3.0}) {
    const double theta = std::atan(ratio * mu);
    double a;
    incline_velocity_gain(theta, mu, 2 * mu, a);
    // Sliding force is exactly mu Fn once the normal oscillation has decayed (e = 0.3 decays it by
    // 1e-30 in 0.1 s): 1e-6 relative.
    const double expected = g * (std::sin(theta) - mu * std::cos(theta));
    EXPECT_NEAR(a, expected, 1e-6 * expected) << "tan(theta)/mu = " << ratio;
  }
}

TEST(Friction, SphereRollsWithFiveSeventhsGSinTheta) {
  // Without rolling resistance and with ample friction (tan theta < 7/2 mu) a solid sphere rolls
  // without slipping: a = g sin(theta) / (1 + I / (m rho^2)) = 5/7 g sin(theta) for rho = r. The
  // contact point sits at rho = r - overlap from the centre (overlap/r ~ 1e-4 here, which moves a by
  // ~1e-4), so compare with rho measured; the tangential spring's oscillation leaves 1e-6.
  const double mu = 0.8, g = 9.81, theta = 0.3, r = 0.01;
  double a, rho;
  incline_velocity_gain(theta, mu, 0.0, a, &rho);
  EXPECT_NEAR(a, g * std::sin(theta) / (1 + 0.4 * r * r / (rho * rho)), 1e-6 * g);
}

// A settled pile pushes on the floor with its weight: 0.1% once the kinetic energy has decayed.
TEST(Statics, RestingPilePushesWithItsWeight) {
  SimulationParams p;
  p.contact.collision_time_s = 5e-4;
  p.contact.restitution = 0.2;
  p.contact.sliding_friction = 0.5;
  p.dt_s = 1e-5;
  Simulation sim(p);
  const int floor = sim.add_wall(floor_plane());
  // Walls on the sides keep the pile together.
  sim.add_wall(std::make_shared<HalfSpaceWall>(std::vector<HalfSpace>{{Vec3(1, 0, 0), -0.0}}));
  sim.add_wall(std::make_shared<HalfSpaceWall>(std::vector<HalfSpace>{{Vec3(-1, 0, 0), -0.1}}));
  sim.add_wall(std::make_shared<HalfSpaceWall>(std::vector<HalfSpace>{{Vec3(0, 1, 0), -0.0}}));
  sim.add_wall(std::make_shared<HalfSpaceWall>(std::vector<HalfSpace>{{Vec3(0, -1, 0), -0.1}}));
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(0.008, 0.01);
  double weight = 0;
  for (int i = 0; i < 4; ++i)
    for (int j = 0; j < 4; ++j)
      for (int k = 0; k < 6; ++k) {
        const size_t q = sim.add_particle(Vec3(0.0125 + 0.025 * i, 0.0125 + 0.025 * j, 0.0125 + 0.025 * k), u(rng), 2000.0);
        weight += sim.particles().mass[q] * 9.81;
      }
  sim.run_until(1.5);
  ASSERT_LT(sim.stats().kinetic_energy, 1e-9 * weight);
  EXPECT_NEAR(sim.wall_force(floor).z(), -weight, 1e-3 * weight);
}

// The same scene gives bit-identical trajectories with one and two threads: pair forces are
// evaluated once and gathered per particle in a fixed order.
TEST(Determinism, ThreadCountDoesNotChangeResults) {
  auto run = [](int threads) {
    Simulation sim = periodic_gas(0.5, 0.5, 6, 11);
    sim.set_threads(threads);
    sim.run_steps(3000);
    return sim.particles().position;
  };
  const auto a = run(1), b = run(2);
  ASSERT_EQ(a.size(), b.size());
  for (size_t i = 0; i < a.size(); ++i) EXPECT_EQ(a[i], b[i]) << i;
}

TEST(Checkpoint, ResumedRunEqualsUninterrupted) {
  Simulation a = periodic_gas(0.5, 0.5, 5, 13);
  a.run_steps(2000);
  const auto state = a.save_state();
  a.run_steps(2000);
  Simulation b = periodic_gas(0.5, 0.5, 5, 13);
  b.load_state(state);
  b.run_steps(2000);
  for (size_t i = 0; i < a.particles().size(); ++i) {
    EXPECT_EQ(a.particles().position[i], b.particles().position[i]);
    EXPECT_EQ(a.particles().omega[i], b.particles().omega[i]);
  }
}

TEST(HalfSpaces, WedgeClosestPointIsEdge) {
  // Solid x <= 0 and z <= 0: a sphere above the edge line (x>0, z>0) touches the edge.
  HalfSpaceWall w({{Vec3(1, 0, 0), 0.0}, {Vec3(0, 0, 1), 0.0}});
  std::vector<WallTouch> t;
  w.touches(Vec3(0.003, 0.5, 0.004), 0.01, t);
  ASSERT_EQ(t.size(), 1u);
  EXPECT_NEAR(t[0].overlap, 0.01 - 0.005, 1e-15);
  EXPECT_NEAR((t[0].normal - Vec3(0.6, 0, 0.8)).norm(), 0.0, 1e-15);
  EXPECT_NEAR((t[0].point - Vec3(0, 0.5, 0)).norm(), 0.0, 1e-15);
  t.clear();
  w.touches(Vec3(-0.02, 0.0, 0.004), 0.01, t);  // above the top face
  ASSERT_EQ(t.size(), 1u);
  EXPECT_NEAR(t[0].overlap, 0.006, 1e-15);
  EXPECT_EQ(t[0].normal, Vec3(0, 0, 1));
}

TEST(Motion, ScreenJerkIsContinuousAndPeriodic) {
  Motion m;
  m.law = make_translation_law("screen_jerk", 0.01, 3.0, 0, 0.2 * M_PI);
  const double period = (M_PI + 0.2 * M_PI) / (2 * M_PI * 3.0);
  double prev = m.pose(0).translation.x();
  for (int s = 1; s <= 10000; ++s) {
    const double x = m.pose(s * period / 5000).translation.x();
    EXPECT_LT(std::abs(x - prev), 0.02 * 0.01 * 5);  // no jumps
    prev = x;
  }
  EXPECT_NEAR(m.pose(0.3 * period).translation.x(), m.pose(1.3 * period).translation.x(), 1e-12);
  EXPECT_NEAR(m.pose(period * M_PI / (M_PI + 0.2 * M_PI)).translation.x(), 0.02, 1e-9);  // peak 2A
}

// A wall that keeps its placement rotation in a body frame: its pose must carry a body point to
// the world exactly as the two maps applied in turn (frame, then motion), and its velocity must be
// the time derivative of that world point (checked by central differences: O(h^2) = 1e-12 relative
// error for h = 1e-6 s on motions of unit time scale, so a tolerance of 1e-7 m/s is loose).
TEST(Motion, BodyFrameComposesWithARotatingTranslatingMotion) {
  Motion m;
  m.law = make_translation_law("sine", 0.02, 3.0, 0, 0);
  m.direction = Vec3(1, 2, -1).normalized();
  m.centre = Vec3(0.3, -0.2, 0.5);
  m.axis = Vec3(0.2, 1, 0.4).normalized();
  m.angular_speed_rad_s = 2.5;
  m.initial_angle_rad = 0.4;
  BodyFrame f;
  f.rotation = Eigen::AngleAxisd(0.2617993877991494, Vec3(0.1, 1, -0.3).normalized()).toRotationMatrix();
  f.centre = Vec3(-0.1, 0.04, 0.5);
  auto world = [&](const Vec3& xb, double t) {
    const Vec3 rest = f.centre + f.rotation * (xb - f.centre);
    return m.pose(t).to_world(rest);
  };
  const Vec3 xb(0.75, 0.01, 0.012);
  for (double t : {0.0, 0.013, 0.2, 1.7}) {
    const Pose p = compose(m.pose(t), f);
    const Vec3 xw = world(xb, t);
    EXPECT_LT((p.to_world(xb) - xw).norm(), 1e-15);
    EXPECT_LT((p.to_body(xw) - xb).norm(), 1e-15);
    EXPECT_LT((p.dir_to_world(Vec3::UnitZ()) - m.pose(t).rotation * f.rotation * Vec3::UnitZ()).norm(), 1e-15);
    const double h = 1e-6;
    const Vec3 fd = (world(xb, t + h) - world(xb, t - h)) / (2 * h);
    EXPECT_LT((p.velocity_at(xw) - fd).norm(), 1e-7) << "t = " << t;
  }
  // Without a motion rotation the frame only rotates: the translation is the motion's own.
  Motion slide;
  slide.law = make_translation_law("linear", 0, 0, 0.5, 0);
  const Pose q = compose(slide.pose(0.2), f);
  EXPECT_EQ(q.translation, slide.pose(0.2).translation);
  EXPECT_EQ(q.velocity, slide.pose(0.2).velocity);
}

// The same tilted face as a wall with rotated vertices and as a wall whose frame holds the
// rotation: the same contacts in the world (to rounding of the two frame changes, 1e-15 m).
TEST(Motion, WallWithABodyFrameTouchesAsItsRotatedGeometry) {
  BodyFrame f;
  f.rotation = Eigen::AngleAxisd(0.2617993877991494, Vec3::UnitY()).toRotationMatrix();
  f.centre = Vec3(0, 0.04, 0.5);
  HalfSpaceWall framed({{Vec3(0, 0, 1), 0.512}});  // the bar top face z = 0.012 above its centre
  framed.set_body_frame(f);
  const Vec3 n = f.rotation * Vec3::UnitZ();
  const Vec3 p0 = f.centre + f.rotation * Vec3(0, 0, 0.012);
  HalfSpaceWall placed({{n, n.dot(p0)}});
  {  // no motion: the frame alone must still be applied (the wall is not "static")
    std::vector<WallTouch> a, b;
    const Vec3 x = p0 + 0.024 * n;
    framed.touches(x, 0.025, a);
    placed.touches(x, 0.025, b);
    ASSERT_EQ(a.size(), 1u);
    ASSERT_EQ(b.size(), 1u);
    EXPECT_LT((a[0].point - b[0].point).norm(), 1e-15);
  }
  Motion m;
  m.law = make_translation_law("screen_jerk", 0.01, 3.0, 0, 0.2 * M_PI);
  framed.set_motion(m);
  placed.set_motion(m);
  for (double t : {0.0, 0.05, 0.11}) {
    framed.set_time(t);
    placed.set_time(t);
    const Vec3 x = p0 + 0.1 * (f.rotation * Vec3::UnitX()) + m.pose(t).translation + 0.024 * n;  // 0.1 m along the face
    std::vector<WallTouch> a, b;
    framed.touches(x, 0.025, a);
    placed.touches(x, 0.025, b);
    ASSERT_EQ(a.size(), 1u);
    ASSERT_EQ(b.size(), 1u);
    EXPECT_NEAR(a[0].overlap, b[0].overlap, 1e-15);
    EXPECT_LT((a[0].normal - b[0].normal).norm(), 1e-15);
    EXPECT_LT((a[0].point - b[0].point).norm(), 1e-15);
    EXPECT_LT((framed.pose().velocity_at(a[0].point) - placed.pose().velocity_at(b[0].point)).norm(), 1e-15);
  }
}

TEST(Boundaries, InsertionFillsWithoutOverlapAndDeletionRemoves) {
  SimulationParams p;
  p.contact.collision_time_s = 1e-3;
  p.dt_s = 2e-5;
  Simulation sim(p);
  BoxInserter ins;
  ins.lo = Vec3(0, 0, 0);
  ins.hi = Vec3(0.1, 0.1, 0.1);
  ins.radius_min_m = 0.004;
  ins.radius_max_m = 0.006;
  ins.density_kg_m3 = 1000;
  sim.add_inserter(ins);
  DeletionHalfSpace del;
  del.normal = -Vec3::UnitZ();
  del.offset = 0.05;  // z < -0.05 leaves
  sim.add_deletion(del);
  sim.step();
  const size_t n = sim.particles().size();
  EXPECT_GT(n, 20u);
  for (size_t i = 0; i < n; ++i)
    for (size_t j = i + 1; j < n; ++j)
      EXPECT_GE((sim.particles().position[i] - sim.particles().position[j]).norm(),
                sim.particles().radius[i] + sim.particles().radius[j] - 1e-12);
  sim.run_until(0.2);  // free fall of ~0.2 m: everything inserted in the first steps is gone
  EXPECT_GT(sim.deleted_particles(), n / 2);
}

// A face that appears inside a sphere (as wear exposes faces) must not push it out: the overlap
// a contact is born with beyond its approach distance is ignored. Energy can then only come from
// gravity: the sphere never rises and its kinetic energy never exceeds m g (fall height).
TEST(FreshFaces, ContactBornDeepDoesNotKick) {
  SimulationParams p;
  p.contact.collision_time_s = 1e-3;
  p.contact.restitution = 0.5;
  p.dt_s = 2e-5;
  Simulation sim(p);
  const double r = 0.01;
  sim.add_particle(Vec3(0, 0, 0.5 * r), r, 1000.0);  // half the radius inside the floor-to-be
  sim.add_wall(floor_plane());
  const double m = sim.particles().mass[0], z0 = 0.5 * r;
  double zmin = z0;
  for (int s = 0; s < 20000; ++s) {
    sim.step();
    const double z = sim.particles().position[0].z();
    zmin = std::min(zmin, z);
    EXPECT_LE(z, z0 + 1e-15);
    EXPECT_LE(sim.stats().kinetic_energy, m * 9.81 * (z0 - zmin) + 1e-15);
  }
  EXPECT_LT(sim.particles().velocity[0].norm(), 1e-6);  // it comes to rest on the new face
}
