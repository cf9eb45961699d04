#pragma once
// Sphere-sphere contacts evaluated kPairLanes at a time (the engine's hot path). The contacts'
// inputs are laid out one array per component, and the loop over lanes runs every operation of
// evaluate_contact_as (contact_laws_impl.h) on all lanes at once: the compiler turns it into vector
// instructions (vsqrtpd, vdivpd), which a loop over one contact at a time cannot use. Branches
// become selects of values computed on both sides.
//
// Bit for bit the scalar law: every lane runs the same IEEE operations in the same order (the
// build never contracts into FMA, and a vector sqrt or division is exact like the scalar one; Eigen's
// 3-vector dot is ((x + y) + z)). PairLanes.SameBitsAsTheScalarLaw in tests/cpp/test_contact_laws.cpp
// compares the two on random contacts; the trajectory fingerprints compare whole runs.
#include <cmath>
#include <cstdint>

#include "contact_laws.h"

namespace tw {

inline constexpr int kPairLanes = 8;

struct PairLanes {
  // Inputs. d = x_i - x_j (periodic image); on every used lane the pair touches, |d|^2 < (r_i + r_j)^2.
  alignas(64) double dx[kPairLanes], dy[kPairLanes], dz[kPairLanes], dist2[kPairLanes];
  alignas(64) double ri[kPairLanes], rj[kPairLanes], mi[kPairLanes], mj[kPairLanes];
  alignas(64) double dvx[kPairLanes], dvy[kPairLanes], dvz[kPairLanes];  // v_i - v_j
  alignas(64) double wix[kPairLanes], wiy[kPairLanes], wiz[kPairLanes];  // omega_i
  alignas(64) double wjx[kPairLanes], wjy[kPairLanes], wjz[kPairLanes];  // omega_j
  // The springs the law has (sliding, rolling, torsion): read, and written back.
  alignas(64) double sx[kPairLanes], sy[kPairLanes], sz[kPairLanes];
  alignas(64) double rx[kPairLanes], ry[kPairLanes], rz[kPairLanes];
  alignas(64) double to[kPairLanes];
  // Outputs: force on i, torques on i and on the partner, elastic energy.
  alignas(64) double fx[kPairLanes], fy[kPairLanes], fz[kPairLanes];
  alignas(64) double tix[kPairLanes], tiy[kPairLanes], tiz[kPairLanes];
  alignas(64) double tpx[kPairLanes], tpy[kPairLanes], tpz[kPairLanes];
  alignas(64) double elastic[kPairLanes];

  // A lane no contact uses: a benign overlapping pair, so no lane divides by zero.
  void pad(int l) {
    dx[l] = 1.0, dy[l] = 0.0, dz[l] = 0.0, dist2[l] = 1.0;
    ri[l] = rj[l] = 0.75, mi[l] = mj[l] = 1.0;
    dvx[l] = dvy[l] = dvz[l] = 0.0;
    wix[l] = wiy[l] = wiz[l] = wjx[l] = wjy[l] = wjz[l] = 0.0;
    sx[l] = sy[l] = sz[l] = 0.0;
    rx[l] = ry[l] = rz[l] = 0.0;
    to[l] = 0.0;
  }
};

// A thread's touching pairs laid out for evaluate_pair_lanes, kGroups groups of lanes, and whose
// they are (the particle, its partner and the neighbour-list entry of each).
struct PairChunk {
  static constexpr int kGroups = 8, kContacts = kGroups * kPairLanes;
  PairLanes lanes[kGroups];
  uint32_t particle[kContacts], partner[kContacts], pair[kContacts];
};

namespace lanes {

// detail::rotate_into_plane, branch-free: the spring (x, y, z) kept in the plane normal to n at
// its length.
[[gnu::always_inline]] inline void rotate_into_plane(double& x, double& y, double& z, double nx, double ny,
                                                     double nz) {
  const double before = (x * x + y * y) + z * z;
  const double s = (x * nx + y * ny) + z * nz;
  const double px = x - s * nx, py = y - s * ny, pz = z - s * nz;
  const double after = (px * px + py * py) + pz * pz;
  const double keep = std::sqrt(before / after);  // used only where after > 0
  const double qx = after > 0.0 ? px * keep : px, qy = after > 0.0 ? py * keep : py, qz = after > 0.0 ? pz * keep : pz;
  x = before == 0.0 ? x : qx, y = before == 0.0 ? y : qy, z = before == 0.0 ? z : qz;
}

// detail::coulomb_spring, branch-free: the spring (x, y, z) driven by v over dt, its force -k x - c v
// capped at `limit` (the force returned in f), the spring reset to give exactly the capped force.
[[gnu::always_inline]] inline void coulomb_spring(double& x, double& y, double& z, double vx, double vy, double vz,
                                                  double dt, double k, double c, double limit, double& fx,
                                                  double& fy, double& fz) {
  x = x + vx * dt, y = y + vy * dt, z = z + vz * dt;
  const double nk = -k;
  fx = nk * x - c * vx, fy = nk * y - c * vy, fz = nk * z - c * vz;
  const double fm2 = (fx * fx + fy * fy) + fz * fz;
  const bool capped = fm2 > limit * limit;
  const double scale = limit / std::sqrt(fm2);  // used only where capped (then fm2 > 0)
  fx = capped ? fx * scale : fx, fy = capped ? fy * scale : fy, fz = capped ? fz * scale : fz;
  const double ik = -(1.0 / k);
  x = capped ? ik * (fx + c * vx) : x;
  y = capped ? ik * (fy + c * vy) : y;
  z = capped ? ik * (fz + c * vz) : z;
}

}  // namespace lanes

// Evaluates all kPairLanes lanes of L (pad the unused ones) with the law Law (a FixedLaw).
template <class Law>
[[gnu::always_inline]] inline void evaluate_pair_lanes(const ContactParams& p, const ContactConstants& kc, double dt,
                                                       PairLanes& L) {
  constexpr bool hertz = Law::kHertz, per_contact = Law::kPerContact, tangential = Law::kTangential;
  constexpr bool rolling = Law::kRolling, torsion = Law::kTorsion;
  constexpr bool needs_eff_radius = hertz || rolling || torsion;
  const double kt_ratio = p.tangential_stiffness_ratio, ct_ratio = p.tangential_damping_ratio;
  const double kr_ratio = p.rolling_stiffness_ratio, cr_ratio = p.rolling_damping_ratio;
  const double ko_ratio = p.torsion_stiffness_ratio, co_ratio = p.torsion_damping_ratio;
  const double mu = p.sliding_friction, mu_r = p.rolling_friction, mu_o = p.torsion_friction;
#pragma omp simd
  for (int l = 0; l < kPairLanes; ++l) {
    // The geometry (Simulation::pair_forces).
    const double dist = std::sqrt(L.dist2[l]);
    const double inv = 1.0 / dist;
    const double nx = inv * L.dx[l], ny = inv * L.dy[l], nz = inv * L.dz[l];
    const double ri = L.ri[l], rj = L.rj[l];
    const double rs = ri + rj;
    const double overlap = rs - dist;
    const double arm_i = ri - 0.5 * overlap, arm_p = rj - 0.5 * overlap;
    const double wx = arm_i * L.wix[l] + arm_p * L.wjx[l];
    const double wy = arm_i * L.wiy[l] + arm_p * L.wjy[l];
    const double wz = arm_i * L.wiz[l] + arm_p * L.wjz[l];
    // v_i + w_i x (-arm_i n) - v_j - w_j x (arm_j n) = (v_i - v_j) - (arm_i w_i + arm_j w_j) x n
    const double rvx = L.dvx[l] - (wy * nz - wz * ny);
    const double rvy = L.dvy[l] - (wz * nx - wx * nz);
    const double rvz = L.dvz[l] - (wx * ny - wy * nx);
    const double mi = L.mi[l], mj = L.mj[l];
    const double eff_mass = mi * mj / (mi + mj);
    const double eff_radius = needs_eff_radius ? ri * rj / rs : 0.0;

    // The law (evaluate_contact_as, detail::normal_force).
    const double vn = (rvx * nx + rvy * ny) + rvz * nz;
    const double vtx = rvx - vn * nx, vty = rvy - vn * ny, vtz = rvz - vn * nz;
    double force, k_tangent, c_scale, elastic;
    if constexpr (hertz) {
      const double sq = std::sqrt(eff_radius * overlap);
      const double sn = 2.0 * kc.e_star * sq;
      const double st = 8.0 * kc.g_star * sq;
      const double kn = 4.0 / 3.0 * kc.e_star * sq;
      const double cn = kc.damping_factor * std::sqrt(sn * eff_mass);
      const double trial = kn * overlap - cn * vn;
      force = trial < 0.0 ? 0.0 : trial;  // std::max(trial, 0.0)
      k_tangent = st;
      c_scale = (tangential || rolling || torsion) ? kc.damping_factor * std::sqrt(st * eff_mass) : 0.0;
      elastic = 0.4 * kn * overlap * overlap;
    } else {
      const double k = per_contact ? eff_mass * kc.k_per_mass : kc.k_ref;
      const double c = per_contact ? eff_mass * kc.c_per_mass : kc.c_ref;
      force = k * overlap - c * vn;
      k_tangent = k;
      c_scale = c;
      elastic = 0.5 * k * overlap * overlap;
    }
    const double normal_force = force < 0.0 ? 0.0 : force;
    double fx = force * nx, fy = force * ny, fz = force * nz;
    double tix = 0.0, tiy = 0.0, tiz = 0.0, tpx = 0.0, tpy = 0.0, tpz = 0.0;
    if constexpr (tangential) {
      const double kt = hertz ? k_tangent : kt_ratio * k_tangent;
      const double ct = hertz ? c_scale : ct_ratio * c_scale;
      double sx = L.sx[l], sy = L.sy[l], sz = L.sz[l], gx, gy, gz;
      lanes::rotate_into_plane(sx, sy, sz, nx, ny, nz);
      lanes::coulomb_spring(sx, sy, sz, vtx, vty, vtz, dt, kt, ct, mu * normal_force, gx, gy, gz);
      L.sx[l] = sx, L.sy[l] = sy, L.sz[l] = sz;
      fx = fx + gx, fy = fy + gy, fz = fz + gz;
      // n x ft, torques -arm n x ft on i and -arm_partner n x ft on the partner
      const double cx = ny * gz - nz * gy, cy = nz * gx - nx * gz, cz = nx * gy - ny * gx;
      tix = tix - arm_i * cx, tiy = tiy - arm_i * cy, tiz = tiz - arm_i * cz;
      tpx = tpx - arm_p * cx, tpy = tpy - arm_p * cy, tpz = tpz - arm_p * cz;
      elastic = elastic + 0.5 * kt * ((sx * sx + sy * sy) + sz * sz);
    }
    const double ox = L.wix[l] - L.wjx[l], oy = L.wiy[l] - L.wjy[l], oz = L.wiz[l] - L.wjz[l];  // rel_omega
    if constexpr (rolling) {
      const double kr = kr_ratio * k_tangent, cr = cr_ratio * c_scale;
      // v_r = -a' (rel_omega x n): (-a') times the cross product
      const double ne = -eff_radius;
      const double vrx = ne * (oy * nz - oz * ny), vry = ne * (oz * nx - ox * nz), vrz = ne * (ox * ny - oy * nx);
      double x = L.rx[l], y = L.ry[l], z = L.rz[l], frx, fry, frz;
      lanes::rotate_into_plane(x, y, z, nx, ny, nz);
      lanes::coulomb_spring(x, y, z, vrx, vry, vrz, dt, kr, cr, mu_r * normal_force, frx, fry, frz);
      L.rx[l] = x, L.ry[l] = y, L.rz[l] = z;
      const double qx = ne * (ny * frz - nz * fry), qy = ne * (nz * frx - nx * frz), qz = ne * (nx * fry - ny * frx);
      tix = tix + qx, tiy = tiy + qy, tiz = tiz + qz;
      tpx = tpx - qx, tpy = tpy - qy, tpz = tpz - qz;
    }
    if constexpr (torsion) {
      const double ko = ko_ratio * k_tangent, co = co_ratio * c_scale;
      const double vo = eff_radius * ((ox * nx + oy * ny) + oz * nz);
      double t = L.to[l] + vo * dt;
      const double trial = -ko * t - co * vo;
      const double limit = mu_o * normal_force;
      const bool capped = std::abs(trial) > limit;
      const double fo = capped ? std::copysign(limit, trial) : trial;
      t = capped ? -(fo + co * vo) / ko : t;
      L.to[l] = t;
      const double af = eff_radius * fo;
      const double qx = af * nx, qy = af * ny, qz = af * nz;
      tix = tix + qx, tiy = tiy + qy, tiz = tiz + qz;
      tpx = tpx - qx, tpy = tpy - qy, tpz = tpz - qz;
    }
    L.fx[l] = fx, L.fy[l] = fy, L.fz[l] = fz;
    L.tix[l] = tix, L.tiy[l] = tiy, L.tiz[l] = tiz;
    L.tpx[l] = tpx, L.tpy[l] = tpy, L.tpz[l] = tpz;
    L.elastic[l] = elastic;
  }
}

}  // namespace tw
