// Contact laws against analytic results: restitution, collision time, Hertz force, friction cap.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <random>

#include "core/contact_laws.h"
#include "core/contact_limits.h"
#include "core/pair_lanes.h"
#include "core/half_space_wall.h"
#include "core/simulation.h"

using namespace tw;

namespace {

SimulationParams linear_params(double tc, double e, double dt) {
  SimulationParams p;
  p.dt_s = dt;
  p.gravity = Vec3::Zero();
  p.contact.collision_time_s = tc;
  p.contact.restitution = e;
  return p;
}

struct Impact {
  double restitution;
  double duration_s;
};

// A sphere thrown at a plane (or at a second sphere) without gravity: outgoing over incoming normal
// speed, and the time the contact lasted.
Impact sphere_plane_impact(double tc, double e, double dt) {
  Simulation sim(linear_params(tc, e, dt));
  sim.add_wall(std::make_shared<HalfSpaceWall>(std::vector<HalfSpace>{{Vec3(0, 0, 1), 0.0}}));
  const double r = 0.01, v = 1.0;
  sim.add_particle(Vec3(0, 0, r + 0.5 * v * dt), r, 2500.0, Vec3(0, 0, -v));
  int first = -1, last = -1;
  for (int s = 0; s < 100000; ++s) {
    sim.step();
    const bool touching = sim.stats().wall_contacts > 0;
    if (touching && first < 0) first = s;
    if (touching) last = s;
    if (first >= 0 && !touching) break;
  }
  return {sim.particles().velocity[0].z() / v, (last - first + 1) * dt};
}

Impact sphere_sphere_impact(double tc, double e, double dt) {
  Simulation sim(linear_params(tc, e, dt));
  const double r = 0.01, v = 0.5;
  sim.add_particle(Vec3(-r - v * dt, 0, 0), r, 2500.0, Vec3(v, 0, 0));
  sim.add_particle(Vec3(r + v * dt, 0, 0), r, 2500.0, Vec3(-v, 0, 0));
  int first = -1, last = -1;
  for (int s = 0; s < 100000; ++s) {
    sim.step();
    const bool touching = sim.stats().particle_contacts > 0;
    if (touching && first < 0) first = s;
    if (touching) last = s;
    if (first >= 0 && !touching) break;
  }
  const double rel_out = sim.particles().velocity[1].x() - sim.particles().velocity[0].x();
  return {rel_out / (2 * v), (last - first + 1) * dt};
}

}  // namespace

TEST(LinearCoefficients, MatchAnalyticOscillator) {
  // Half period of the damped oscillator pi / sqrt(k/m - (c/2m)^2) equals tc, and
  // exp(-c/(2m) tc) equals e (Luding 2008, eqs. 6-7): exact algebra, so 1e-12.
  double k, c;
  const double m = 0.3, tc = 1e-3, e = 0.4;
  linear_coefficients(tc, e, m, k, c);
  const double w = std::sqrt(k / m - std::pow(c / (2 * m), 2));
  EXPECT_NEAR(M_PI / w, tc, 1e-12 * tc);
  EXPECT_NEAR(std::exp(-c / (2 * m) * tc), e, 1e-12);
}

// Velocity Verlet with a dashpot evaluated at the half-step velocity has an O(dt/tc) error in the
// restitution; at dt = tc/1000 that is below 0.2%, and the error shrinks linearly with dt.
TEST(LinearLaw, SpherePlaneRestitution) {
  for (double e : {0.1, 0.5, 0.9}) {
    const double tc = 1e-3;
    const Impact imp = sphere_plane_impact(tc, e, tc / 1000);
    EXPECT_NEAR(imp.restitution, e, 2e-3) << "e = " << e;
  }
}

TEST(LinearLaw, SphereSphereRestitution) {
  for (double e : {0.1, 0.5, 0.9}) {
    const double tc = 1e-3;
    const Impact imp = sphere_sphere_impact(tc, e, tc / 1000);
    EXPECT_NEAR(imp.restitution, e, 2e-3) << "e = " << e;
  }
}

TEST(LinearLaw, RestitutionErrorShrinksWithStep) {
  const double tc = 1e-3, e = 0.5;
  const double coarse = std::abs(sphere_plane_impact(tc, e, tc / 50).restitution - e);
  const double fine = std::abs(sphere_plane_impact(tc, e, tc / 500).restitution - e);
  EXPECT_LT(fine, 0.2 * coarse + 1e-6);
  EXPECT_LT(coarse, 0.05);  // the default step tc/50 is within 5%
}

// The contact lasts the collision time: steps are counted whole, so the measured duration is exact
// to within two steps (one at each end).
TEST(LinearLaw, ContactLastsCollisionTime) {
  const double tc = 1e-3, dt = tc / 500;
  EXPECT_NEAR(sphere_plane_impact(tc, 0.5, dt).duration_s, tc, 2 * dt);
  EXPECT_NEAR(sphere_sphere_impact(tc, 0.5, dt).duration_s, tc, 2 * dt);
}

TEST(LinearLaw, ReferenceScalingUsesOneStiffness) {
  // Thesis convention: k from two reference spheres; a pair of reference spheres gets exactly the
  // set restitution, a sphere on a wall (reduced mass twice as large) a different one.
  SimulationParams p = linear_params(1e-3, 0.5, 1e-6);
  p.contact.linear_scaling = LinearScaling::Reference;
  const double r = 0.01, rho = 2500.0;
  p.contact.reference_mass_kg = rho * 4.0 / 3.0 * M_PI * r * r * r;
  Simulation sim(p);
  EXPECT_NEAR(sim.collision_time_for(r, rho), 1e-3, 1e-12);
}

TEST(HertzLaw, ForceIsHertzian) {
  // F = 4/3 E* sqrt(R*) d^1.5 with E* = E / (2 (1 - nu^2)) for two equal materials (Johnson 1985).
  ContactParams p;
  p.normal_model = NormalModel::HertzMindlin;
  p.youngs_modulus_pa = 1e8;
  p.poisson_ratio = 0.25;
  p.restitution = 1.0;
  ContactGeometry g{Vec3::UnitZ(), 1e-4, 0.01, 0.01, Vec3::Zero(), Vec3::Zero(), 0.01, 0.005};
  ContactHistory h;
  const auto r = evaluate_contact(p, g, 1e-6, h);
  const double e_star = 1e8 / (2 * (1 - 0.0625));
  EXPECT_NEAR(r.normal_force, 4.0 / 3.0 * e_star * std::sqrt(0.005) * std::pow(1e-4, 1.5), 1e-9 * r.normal_force);
}

TEST(Friction, TangentialForceCappedAtCoulomb) {
  ContactParams p;
  p.collision_time_s = 1e-3;
  p.restitution = 0.5;
  p.sliding_friction = 0.3;
  ContactGeometry g{Vec3::UnitZ(), 1e-5, 0.01, 0.0, Vec3(1, 0, 0), Vec3::Zero(), 0.01, 0.01};
  ContactHistory h;
  ContactResult r{};
  for (int s = 0; s < 1000; ++s) r = evaluate_contact(p, g, 1e-5, h);
  const Vec3 ft = r.force_i - r.force_i.dot(g.normal) * g.normal;
  EXPECT_NEAR(ft.norm(), 0.3 * r.normal_force, 1e-12 * r.normal_force);
  EXPECT_LT(ft.x(), 0.0);  // opposes sliding
}

// --- the time-step limits (contact_limits.h) ------------------------------------------------------

TEST(ContactLimits, OneDampedModeGivesTheCentralDifferenceBound) {
  // Belytschko, Liu & Moran 2000, section 6.2: dt_max = 2 (sqrt(1 + z^2) - z) / w for one damped
  // mode (w = sqrt(pi^2 + ln^2 e) / tc, z = -ln e / sqrt(pi^2 + ln^2 e)). The bisection stops at
  // 2^-60 of its bracket and the eigenvalues are good to ~1e-15: 1e-8 relative is ample.
  for (double e : {1.0, 0.5, 0.1, 0.01}) {
    ContactParams p;
    p.collision_time_s = 1e-4;
    p.restitution = e;
    const double le = std::log(e), q = std::sqrt(M_PI * M_PI + le * le);
    const double w = q / 1e-4, z = -le / q;
    const StabilityLimit lim = stability_limit(p, SphereContact{0.005, 2500.0, false}, 1.0);
    EXPECT_EQ(lim.spring, LimitingSpring::Normal);
    EXPECT_NEAR(lim.dt_s, 2.0 / w * (std::sqrt(1 + z * z) - z), 1e-8 * lim.dt_s) << "e = " << e;
    EXPECT_TRUE(is_stable(p, SphereContact{0.005, 2500.0, false}, 0.999 * lim.dt_s, 1.0));
    EXPECT_FALSE(is_stable(p, SphereContact{0.005, 2500.0, false}, 1.001 * lim.dt_s, 1.0));
  }
}

TEST(ContactLimits, ReplayedCollisionAtAFineStepHasTheSetRestitution) {
  // At tc/1000 the replay resolves the collision: the rebound is e to the scheme's O(dt) error
  // (0.2% at tc/1000, as the impacts above); the energy-safe limit of e = 0.5 lies between the
  // onset failures found by the scan (0.379 tc, tests/python/test_extremes.py checks the engine).
  ContactParams p;
  p.collision_time_s = 1e-4;
  p.restitution = 0.5;
  const SphereContact c{0.005, 2500.0, false};
  for (double r : replay_restitution(p, c, 1e-7, 1.0, 4)) EXPECT_NEAR(r, 0.5, 0.002);
  const double limit = energy_safe_limit(p, c, 1.0);
  EXPECT_NEAR(limit / 1e-4, 0.379, 0.002);
  EXPECT_TRUE(energy_safe(p, c, 0.98 * limit, 1.0));
}

TEST(ContactLimits, HertzCollisionTimeFallsAsTheImpactSpeedToTheMinusOneFifth) {
  // Johnson 1985, eq. 11.24: tc = 2.87 (m^2 / (R E*^2 v))^(1/5); the overlap grows as v^(4/5).
  ContactParams p;
  p.normal_model = NormalModel::HertzMindlin;
  p.youngs_modulus_pa = 1e7;
  const double m = 1e-3, r = 0.005;
  EXPECT_NEAR(collision_time_at(p, m, r, 100.0) / collision_time_at(p, m, r, 1.0), std::pow(100.0, -0.2), 1e-12);
  EXPECT_NEAR(impact_overlap(p, m, r, 100.0) / impact_overlap(p, m, r, 1.0), std::pow(100.0, 0.8), 1e-12);
  EXPECT_EQ(p.collision_time(m, r), collision_time_at(p, m, r, p.hertz_reference_speed_m_s));
  EXPECT_EQ(contact_constants(p).e_star, hertz_effective_modulus(p));
  EXPECT_EQ(hertz_effective_modulus(p), 1e7 / (2 * (1 - 0.3 * 0.3)));
}

// The lane-parallel pair loop (core/pair_lanes.h) against the scalar law, bit for bit, on random
// contacts: approaching and separating (the Hertz force's clamp), springs zero, in the plane,
// tilted out of it and long enough to be capped (Coulomb), for law shapes with and without
// sliding, rolling and torsion springs.
namespace {

template <class Law>
void expect_lanes_match_scalar(const ContactParams& cp, uint32_t seed) {
  const ContactConstants kc = contact_constants(cp);
  const double dt = 1e-5;
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0), pos(0.0, 1.0);
  auto bits = [](double x) { uint64_t b; std::memcpy(&b, &x, 8); return b; };
  auto vec = [&](double s) { return Vec3(s * u(rng), s * u(rng), s * u(rng)); };
  int capped = 0, clamped = 0, fresh = 0;
  for (int round = 0; round < 400; ++round) {
    PairLanes L;
    struct Scalar { Vec3 spring, roll; double twist; ContactResult r; } expect[kPairLanes];
    for (int l = 0; l < kPairLanes; ++l) {
      const double ri = 0.004 + 0.02 * pos(rng), rj = 0.004 + 0.02 * pos(rng);
      const double mi = 2500.0 * 4.18879 * ri * ri * ri, mj = 2500.0 * 4.18879 * rj * rj * rj;
      const double rs = ri + rj;
      Vec3 d = vec(1.0).normalized() * (rs * (1.0 - std::pow(10.0, -1.3 - 5.0 * pos(rng))));  // overlaps 5e-8 to 5e-2 rs
      const Vec3 dv = vec(std::pow(10.0, -3.0 + 3.0 * pos(rng))), wi = vec(50.0 * pos(rng)), wj = vec(50.0 * pos(rng));
      const int kind = l % 4;
      const Vec3 n0 = d.normalized();
      Vec3 spring = kind == 0 ? Vec3::Zero() : vec(std::pow(10.0, -7.0 + 4.0 * pos(rng)));
      if (kind == 1) spring -= spring.dot(n0) * n0;  // in the plane
      Vec3 roll = kind == 0 ? Vec3::Zero() : vec(std::pow(10.0, -7.0 + 4.0 * pos(rng)));
      if (kind == 2) roll -= roll.dot(n0) * n0;
      double twist = kind == 0 ? 0.0 : std::pow(10.0, -7.0 + 4.0 * pos(rng)) * u(rng);
      fresh += kind == 0;
      L.dx[l] = d[0], L.dy[l] = d[1], L.dz[l] = d[2], L.dist2[l] = d.squaredNorm();
      L.ri[l] = ri, L.rj[l] = rj, L.mi[l] = mi, L.mj[l] = mj;
      L.dvx[l] = dv[0], L.dvy[l] = dv[1], L.dvz[l] = dv[2];
      L.wix[l] = wi[0], L.wiy[l] = wi[1], L.wiz[l] = wi[2];
      L.wjx[l] = wj[0], L.wjy[l] = wj[1], L.wjz[l] = wj[2];
      L.sx[l] = spring[0], L.sy[l] = spring[1], L.sz[l] = spring[2];
      L.rx[l] = roll[0], L.ry[l] = roll[1], L.rz[l] = roll[2];
      L.to[l] = twist;
      // The geometry as the pair loop built it one contact at a time before the lanes (the reference
      // trajectories were made so), then the law.
      const double dist = std::sqrt(L.dist2[l]);
      ContactGeometry g;
      g.normal = (1.0 / dist) * d;
      g.overlap = rs - dist;
      g.arm_i = ri - 0.5 * g.overlap;
      g.arm_partner = rj - 0.5 * g.overlap;
      g.rel_velocity = dv - (g.arm_i * wi + g.arm_partner * wj).cross(g.normal);
      g.rel_omega = wi - wj;
      g.eff_mass = mi * mj / (mi + mj);
      g.eff_radius = ri * rj / rs;
      expect[l].spring = spring;
      expect[l].roll = roll;
      expect[l].twist = twist;
      expect[l].r = evaluate_contact_as<Law>(cp, kc, g, dt,
                                             SpringRef{&expect[l].spring, &expect[l].roll, &expect[l].twist});
      const double fn = expect[l].r.normal_force;
      clamped += fn == 0.0;
      if (Law::kTangential) capped += (expect[l].r.force_i - (expect[l].r.force_i.dot(g.normal)) * g.normal).norm() >= 0.999999 * cp.sliding_friction * fn && fn > 0.0;
    }
    evaluate_pair_lanes<Law>(cp, kc, dt, L);
    for (int l = 0; l < kPairLanes; ++l) {
      const ContactResult& r = expect[l].r;
      const double got[] = {L.fx[l], L.fy[l], L.fz[l], L.tix[l], L.tiy[l], L.tiz[l], L.tpx[l], L.tpy[l], L.tpz[l],
                            L.elastic[l], L.sx[l], L.sy[l], L.sz[l], L.rx[l], L.ry[l], L.rz[l], L.to[l]};
      // A spring the law does not have is left as it was, in both.
      const Vec3 s = expect[l].spring, q = expect[l].roll;
      const double want[] = {r.force_i[0], r.force_i[1], r.force_i[2], r.torque_i[0], r.torque_i[1], r.torque_i[2],
                             r.torque_partner[0], r.torque_partner[1], r.torque_partner[2], r.elastic_energy,
                             s[0], s[1], s[2], q[0], q[1], q[2], expect[l].twist};
      for (int c = 0; c < 17; ++c)
        ASSERT_EQ(bits(got[c]), bits(want[c])) << "round " << round << " lane " << l << " component " << c << ": "
                                               << got[c] << " vs " << want[c];
    }
  }
  // The cases the selects stand for were all met.
  EXPECT_GT(fresh, 100);
  EXPECT_GT(clamped, 10);
  if (Law::kTangential) {
    EXPECT_GT(capped, 100);
  }
}

}  // namespace

TEST(PairLanes, SameBitsAsTheScalarLaw) {
  ContactParams hm;
  hm.normal_model = NormalModel::HertzMindlin;
  hm.youngs_modulus_pa = 5e7;
  hm.restitution = 0.3;
  hm.sliding_friction = 0.25;
  expect_lanes_match_scalar<FixedLaw<true, false, true, false, false>>(hm, 1);
  expect_lanes_match_scalar<FixedLaw<true, false, false, false, false>>(hm, 2);
  hm.rolling_friction = 0.1;
  hm.torsion_friction = 0.05;
  expect_lanes_match_scalar<FixedLaw<true, false, true, true, true>>(hm, 6);
  expect_lanes_match_scalar<FixedLaw<true, false, false, true, false>>(hm, 7);
  expect_lanes_match_scalar<FixedLaw<true, false, true, false, true>>(hm, 8);
  ContactParams lin;
  lin.collision_time_s = 1e-4;
  lin.restitution = 0.5;
  lin.sliding_friction = 0.5;
  expect_lanes_match_scalar<FixedLaw<false, true, true, false, false>>(lin, 3);
  expect_lanes_match_scalar<FixedLaw<false, true, false, false, false>>(lin, 4);
  lin.linear_scaling = LinearScaling::Reference;
  lin.reference_mass_kg = 1e-3;
  expect_lanes_match_scalar<FixedLaw<false, false, true, false, false>>(lin, 5);
  lin.rolling_friction = 0.4;  // as the vibrating screen's scenes
  lin.torsion_friction = 0.1;
  expect_lanes_match_scalar<FixedLaw<false, false, true, true, true>>(lin, 9);
  lin.linear_scaling = LinearScaling::PerContact;
  expect_lanes_match_scalar<FixedLaw<false, true, true, true, true>>(lin, 10);
}
