#pragma once
// Sphere-sphere contacts evaluated kPairLanes at a time, for the laws without rolling and torsion
// (the engine's hot path). The contacts' inputs are laid out one array per component, and the loop
// over lanes runs every operation of evaluate_contact_as (contact_laws_impl.h) on all lanes at once:
// the compiler turns it into vector instructions (vsqrtpd, vdivpd), which the scalar loop, one
// contact at a time, cannot use. Branches become selects of values computed on both sides.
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
  // Inputs. d = x_i - x_j (periodic image), |d|^2 < (r_i + r_j)^2 on every used lane.
  alignas(64) double dx[kPairLanes], dy[kPairLanes], dz[kPairLanes], dist2[kPairLanes];
  alignas(64) double ri[kPairLanes], rj[kPairLanes], mi[kPairLanes], mj[kPairLanes];
  alignas(64) double dvx[kPairLanes], dvy[kPairLanes], dvz[kPairLanes];  // v_i - v_j
  alignas(64) double wix[kPairLanes], wiy[kPairLanes], wiz[kPairLanes];  // omega_i
  alignas(64) double wjx[kPairLanes], wjy[kPairLanes], wjz[kPairLanes];  // omega_j
  // The sliding spring: read, and written back (the law's tangential spring only).
  alignas(64) double sx[kPairLanes], sy[kPairLanes], sz[kPairLanes];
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
  }
};

// A thread's touching pairs laid out for evaluate_pair_lanes, kGroups groups of lanes, and whose
// they are (the particle, its partner and the neighbour-list entry of each).
struct PairChunk {
  static constexpr int kGroups = 8, kContacts = kGroups * kPairLanes;
  PairLanes lanes[kGroups];
  uint32_t particle[kContacts], partner[kContacts], pair[kContacts];
};

// Evaluates all kPairLanes lanes of L (pad the unused ones) with the law Law, which has neither
// rolling nor torsion resistance (a FixedLaw).
template <class Law>
[[gnu::always_inline]] inline void evaluate_pair_lanes(const ContactParams& p, const ContactConstants& kc, double dt,
                                                       PairLanes& L) {
  static_assert(!Law::kRolling && !Law::kTorsion, "the lanes carry the sliding spring only");
  constexpr bool hertz = Law::kHertz, per_contact = Law::kPerContact, tangential = Law::kTangential;
  const double kt_ratio = p.tangential_stiffness_ratio, ct_ratio = p.tangential_damping_ratio;
  const double mu = p.sliding_friction;
#pragma omp simd
  for (int l = 0; l < kPairLanes; ++l) {
    // The geometry (Simulation::pair_forces_as).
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
    const double rvx = L.dvx[l] - (wy * nz - wz * ny);
    const double rvy = L.dvy[l] - (wz * nx - wx * nz);
    const double rvz = L.dvz[l] - (wx * ny - wy * nx);
    const double mi = L.mi[l], mj = L.mj[l];
    const double eff_mass = mi * mj / (mi + mj);

    // The law (evaluate_contact_as, detail::normal_force).
    const double vn = (rvx * nx + rvy * ny) + rvz * nz;
    const double vtx = rvx - vn * nx, vty = rvy - vn * ny, vtz = rvz - vn * nz;
    double force, k_tangent, c_scale, elastic;
    if constexpr (hertz) {
      const double eff_radius = ri * rj / rs;
      const double sq = std::sqrt(eff_radius * overlap);
      const double sn = 2.0 * kc.e_star * sq;
      const double st = 8.0 * kc.g_star * sq;
      const double kn = 4.0 / 3.0 * kc.e_star * sq;
      const double cn = kc.damping_factor * std::sqrt(sn * eff_mass);
      const double trial = kn * overlap - cn * vn;
      force = trial < 0.0 ? 0.0 : trial;  // std::max(trial, 0.0)
      k_tangent = st;
      c_scale = tangential ? kc.damping_factor * std::sqrt(st * eff_mass) : 0.0;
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
      double sx = L.sx[l], sy = L.sy[l], sz = L.sz[l];
      // detail::rotate_into_plane
      const double before = (sx * sx + sy * sy) + sz * sz;
      const double sn = (sx * nx + sy * ny) + sz * nz;
      const double px = sx - sn * nx, py = sy - sn * ny, pz = sz - sn * nz;
      const double after = (px * px + py * py) + pz * pz;
      const double keep = std::sqrt(before / after);  // used only where after > 0
      const double qx = after > 0.0 ? px * keep : px, qy = after > 0.0 ? py * keep : py,
                   qz = after > 0.0 ? pz * keep : pz;
      sx = before == 0.0 ? sx : qx, sy = before == 0.0 ? sy : qy, sz = before == 0.0 ? sz : qz;
      // detail::coulomb_spring
      sx = sx + vtx * dt, sy = sy + vty * dt, sz = sz + vtz * dt;
      const double nk = -kt;
      double gx = nk * sx - ct * vtx, gy = nk * sy - ct * vty, gz = nk * sz - ct * vtz;
      const double fm2 = (gx * gx + gy * gy) + gz * gz;
      const double limit = mu * normal_force;
      const bool capped = fm2 > limit * limit;
      const double scale = limit / std::sqrt(fm2);  // used only where capped (then fm2 > 0)
      gx = capped ? gx * scale : gx, gy = capped ? gy * scale : gy, gz = capped ? gz * scale : gz;
      const double ik = -(1.0 / kt);
      sx = capped ? ik * (gx + ct * vtx) : sx;
      sy = capped ? ik * (gy + ct * vty) : sy;
      sz = capped ? ik * (gz + ct * vtz) : sz;
      L.sx[l] = sx, L.sy[l] = sy, L.sz[l] = sz;
      fx = fx + gx, fy = fy + gy, fz = fz + gz;
      // n x ft, torques -arm n x ft on i and -arm_partner n x ft on the partner
      const double cx = ny * gz - nz * gy, cy = nz * gx - nx * gz, cz = nx * gy - ny * gx;
      tix = 0.0 - arm_i * cx, tiy = 0.0 - arm_i * cy, tiz = 0.0 - arm_i * cz;
      tpx = 0.0 - arm_p * cx, tpy = 0.0 - arm_p * cy, tpz = 0.0 - arm_p * cz;
      elastic = elastic + 0.5 * kt * ((sx * sx + sy * sy) + sz * sz);
    }
    L.fx[l] = fx, L.fy[l] = fy, L.fz[l] = fz;
    L.tix[l] = tix, L.tiy[l] = tiy, L.tiz[l] = tiz;
    L.tpx[l] = tpx, L.tpy[l] = tpy, L.tpz[l] = tpz;
    L.elastic[l] = elastic;
  }
}

}  // namespace tw
