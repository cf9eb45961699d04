#include "simulation.h"

#include <omp.h>

#include <algorithm>
#include <bit>
#include <cmath>
#include <limits>
#include <stdexcept>

#include "pair_lanes.h"
#include "work_split.h"

namespace tw {

namespace {

// Estimated costs that split the force loops between threads (work_split.h), in units of one
// neighbour-list entry out of contact. Fitted on the settled 10,240-sphere peer bed (bench peer)
// with an analytic and a triangle-mesh floor, so that the costs a one-thread run measures (cycle
// counts over each half of the particles) split within 1% (pair loop) and 8% (particle pass) at
// both floors (docs/performance.md).
// Pair loop: a particle's own work 3, an entry 1, an entry in contact (its layout and its lane of
// the Hertz-Mindlin kernel) 10 more. Particle pass: a particle (its loads, stores and kick) 1, a
// reverse entry 1, one in contact (its reaction's loads) 1 more, a particle with a wall on its
// list 8 (the candidate walls' queries), and each contact it had at the last step with wall w 24
// times w's contact_cost() (the contact's law and the wall's query: a plane's 1; a mesh's 1.75 on its
// flat patches, 3 when searched).
constexpr double kPairParticleCost = 3.0, kPairEntryCost = 1.0, kPairContactCost = 10.0;
constexpr double kPassParticleCost = 1.0, kPassEntryCost = 1.0, kPassContactCost = 1.0, kWallListedCost = 8.0,
                 kWallContactCost = 24.0;

// A wall feature as kept in a contact's state: the hint for the next step's search (-1 where it
// does not fit; a hint of -1 only means a full search).
inline int32_t feature32(int64_t f) {
  return f >= 0 && f <= std::numeric_limits<int32_t>::max() ? static_cast<int32_t>(f) : -1;
}

// The half kick's factors half_dt / m and half_dt / I of particles [first, last), in a loop of
// their own: it runs as vector divisions, where the kick's loop would wait on two scalar divisions
// per particle. The same divisions, so the same bits.
inline void kick_factors(const double* __restrict mass, const double* __restrict inertia, double half_dt,
                         size_t first, size_t last, double* __restrict lin, double* __restrict ang) {
#pragma omp simd
  for (size_t i = first; i < last; ++i) {
    lin[i] = half_dt / mass[i];
    ang[i] = half_dt / inertia[i];
  }
}

// Half a velocity-Verlet kick (Allen & Tildesley 1987, eq. 3.19): over half_dt = dt / 2.
inline void half_kick(Vec3& v, Vec3& w, const Vec3& f, const Vec3& t, double lin, double ang) {
  v += lin * f;  // (half_dt / m) f
  w += ang * t;  // (half_dt / I) t
}

}  // namespace

Simulation::Simulation(SimulationParams params) : params_(std::move(params)) {
  params_.contact.validate();
  if (params_.dt_s < 0 || !std::isfinite(params_.dt_s))
    throw std::invalid_argument("simulation.dt_s: expected >= 0 (0 = the default fraction of the collision time)");
  if (params_.threads < 1) throw std::invalid_argument("simulation.threads: expected >= 1");
  dt_ = params_.dt_s;
  const ContactParams& cp = params_.contact;
  contact_k_ = contact_constants(cp);  // the parameters are fixed for the simulation's life
  neighbors_.set_springs(cp.has_tangential(), cp.has_rolling(), cp.has_torsion());
  if (dt_ == 0.0 && params_.contact.normal_model == NormalModel::LinearSpringDashpot &&
      params_.contact.linear_scaling == LinearScaling::PerContact)
    dt_ = kDefaultDtFraction * params_.contact.collision_time_s;
}

size_t Simulation::add_particle(const Vec3& x, double radius, double density, const Vec3& v) {
  const size_t i = particles_.add(x, radius, density, v);
  particles_.force[i] = particles_.mass[i] * params_.gravity;  // first half kick feels gravity
  wall_history_.emplace_back();
  neighbors_.invalidate();
  wall_candidates_.invalidate();
  return i;
}

int Simulation::add_wall(std::shared_ptr<Wall> wall) {
  if (!wall) throw std::invalid_argument("add_wall: wall is null");
  wall->set_time(time_);
  walls_.push_back(std::move(wall));
  wall_candidates_.invalidate();
  forces_valid_ = false;
  return static_cast<int>(walls_.size()) - 1;
}

void Simulation::set_periodic(int axis, double lo, double hi) {
  if (axis < 0 || axis > 2) throw std::invalid_argument("periodic axis: expected 0, 1 or 2");
  if (!(hi > lo)) throw std::invalid_argument("periodic bounds: expected hi > lo");
  periodic_.periodic[axis] = true;
  periodic_.lo[axis] = lo;
  periodic_.hi[axis] = hi;
  neighbors_.invalidate();
  wall_candidates_.invalidate();
}

void Simulation::set_threads(int n) {
  if (n < 1) throw std::invalid_argument("threads: expected >= 1");
  params_.threads = n;
}

double Simulation::collision_time_for(double radius, double density) const {
  const double m = density * 4.0 / 3.0 * M_PI * radius * radius * radius;
  return params_.contact.collision_time(0.5 * m, 0.5 * radius);
}

double Simulation::smallest_collision_time() const {
  double tc = std::numeric_limits<double>::infinity();
  for (size_t i = 0; i < particles_.size(); ++i)
    tc = std::min(tc, params_.contact.collision_time(0.5 * particles_.mass[i], 0.5 * particles_.radius[i]));
  for (const auto& ins : inserters_)
    tc = std::min(tc, collision_time_for(ins.radius_min_m, ins.density_kg_m3));
  return tc;
}

void Simulation::ensure_time_step() {
  if (dt_ > 0) return;
  const double tc = smallest_collision_time();
  if (!std::isfinite(tc))
    throw std::invalid_argument("simulation.dt_s: cannot default the time step without particles; set dt_s");
  dt_ = kDefaultDtFraction * tc;
}

void Simulation::ensure_skin() {
  if (neighbors_.skin > 0) return;
  if (params_.skin_m > 0) { neighbors_.skin = params_.skin_m; return; }
  double rmin = std::numeric_limits<double>::infinity();
  for (double r : particles_.radius) rmin = std::min(rmin, r);
  for (const auto& ins : inserters_) rmin = std::min(rmin, ins.radius_min_m);
  if (std::isfinite(rmin)) neighbors_.skin = 0.2 * rmin;  // rebuild every ~0.1 r of travel
}

bool Simulation::overlaps_anything(const Vec3& x, double r, const std::vector<uint32_t>& near) const {
  for (uint32_t j : near) {
    const Vec3 d = periodic_.wrap_delta(x - particles_.position[j]);
    const double s = r + particles_.radius[j];
    if (d.squaredNorm() < s * s) return true;
  }
  std::vector<WallTouch> t;
  for (const auto& w : walls_) {
    w->touches(x, r, t);
    if (!t.empty()) return true;
  }
  return false;
}

void Simulation::insert_particles() {
  for (auto& ins : inserters_) {
    const int want = ins.due(dt_);
    if (want == 0) continue;  // a rate inserter owes less than one sphere this step: no scan
    // Candidates that could overlap a new sphere: those near the box (one scan, then each attempt
    // tests only these).
    std::vector<uint32_t> near;
    double rmax = ins.radius_max_m;
    for (double r : particles_.radius) rmax = std::max(rmax, r);
    const Vec3 lo = ins.lo - Vec3::Constant(2 * rmax), hi = ins.hi + Vec3::Constant(2 * rmax);
    for (size_t j = 0; j < particles_.size(); ++j) {
      const Vec3& x = particles_.position[j];
      bool in = true;
      for (int a = 0; a < 3; ++a) in &= periodic_.periodic[a] || (x[a] >= lo[a] && x[a] <= hi[a]);
      if (in) near.push_back(static_cast<uint32_t>(j));
    }
    const size_t before = particles_.size();
    ins.insert(particles_, want, dt_, [&](const Vec3& x, double r) {
      if (overlaps_anything(x, r, near)) return true;
      near.push_back(static_cast<uint32_t>(particles_.size()));  // the sphere about to be added
      return false;
    });
    for (size_t i = before; i < particles_.size(); ++i) {
      particles_.force[i] = particles_.mass[i] * params_.gravity;
      wall_history_.emplace_back();
    }
    if (particles_.size() != before) {
      neighbors_.invalidate();
      wall_candidates_.invalidate();
    }
  }
}

void Simulation::delete_particles() {
  if (deletions_.empty()) return;
  const size_t n = particles_.size();
  std::vector<uint8_t> flag(n, 0);
  size_t count = 0;
  for (size_t i = 0; i < n; ++i)
    for (const auto& d : deletions_)
      if (d.removes(particles_.position[i])) { flag[i] = 1; ++count; break; }
  if (count == 0) return;
  std::vector<int64_t> new_index(n);
  int64_t k = 0;
  for (size_t i = 0; i < n; ++i) new_index[i] = flag[i] ? -1 : k++;
  neighbors_.remap(new_index);
  wall_candidates_.invalidate();
  size_t w = 0;
  for (size_t i = 0; i < n; ++i)
    if (!flag[i]) wall_history_[w++] = std::move(wall_history_[i]);
  wall_history_.resize(w);
  particles_.remove_flagged(flag);
  deleted_ += count;
}

// Each pair is evaluated once, by the thread that owns its first particle i, which sums its own
// share (gravity first, then its pairs in list order) and leaves the reaction for j. Every sum has a
// fixed order, so results do not depend on the thread count. Everything the loop reads is taken
// into local restrict pointers and copies: a store through one vector could otherwise alias
// another's data pointer or the parameters, and the compiler would reload them after every store.
double Simulation::pair_forces() {
  double elastic = 0.0;
  dispatch_law(params_.contact, [&](auto law) { elastic = pair_forces_as<decltype(law)>(); });
  return elastic;
}

// What a chunk's contacts read and write besides their layout.
struct PairArrays {
  const Vec3* __restrict vel;
  const Vec3* __restrict omega;
  const double* __restrict radius;
  const double* __restrict mass;
  Vec3* __restrict force;
  Vec3* __restrict torque;
  Vec3* __restrict reaction;
  Vec3* __restrict reaction_torque;
  Vec3* __restrict sliding;
  Vec3* __restrict rolling;
  double* __restrict torsion;
  const uint32_t* __restrict rslot;
};

// Completes the layout of a chunk's used contacts (the particles' radii, masses, velocities and the
// springs), evaluates them, and adds their results in the order they were laid out: to the forces
// and torques of their particles, to the pair reactions and springs, and to the running elastic
// energy, which it returns.
template <class Law>
[[gnu::noinline]] static double flush_pair_chunk(PairChunk& C, int used, const PairArrays& A, const ContactParams& cp,
                                                 const ContactConstants& kc, double dt, double elastic) {
  for (int c = 0; c < used; ++c) {
    PairLanes& L = C.lanes[c / kPairLanes];
    const int l = c % kPairLanes;
    const uint32_t i = C.particle[c], j = C.partner[c], k = C.pair[c];
    L.ri[l] = A.radius[i], L.rj[l] = A.radius[j], L.mi[l] = A.mass[i], L.mj[l] = A.mass[j];
    const Vec3 dv = A.vel[i] - A.vel[j];
    L.dvx[l] = dv[0], L.dvy[l] = dv[1], L.dvz[l] = dv[2];
    L.wix[l] = A.omega[i][0], L.wiy[l] = A.omega[i][1], L.wiz[l] = A.omega[i][2];
    L.wjx[l] = A.omega[j][0], L.wjy[l] = A.omega[j][1], L.wjz[l] = A.omega[j][2];
    if constexpr (Law::kTangential) L.sx[l] = A.sliding[k][0], L.sy[l] = A.sliding[k][1], L.sz[l] = A.sliding[k][2];
    if constexpr (Law::kRolling) L.rx[l] = A.rolling[k][0], L.ry[l] = A.rolling[k][1], L.rz[l] = A.rolling[k][2];
    if constexpr (Law::kTorsion) L.to[l] = A.torsion[k];
  }
  const int groups = (used + kPairLanes - 1) / kPairLanes;
  for (int l = used; l < groups * kPairLanes; ++l) C.lanes[l / kPairLanes].pad(l % kPairLanes);
  for (int g = 0; g < groups; ++g) evaluate_pair_lanes<Law>(cp, kc, dt, C.lanes[g]);
  for (int c = 0; c < used; ++c) {
    const PairLanes& L = C.lanes[c / kPairLanes];
    const int l = c % kPairLanes;
    const uint32_t i = C.particle[c], k = C.pair[c], q = A.rslot[k];
    const Vec3 f(L.fx[l], L.fy[l], L.fz[l]);
    A.force[i] += f;
    A.torque[i] += Vec3(L.tix[l], L.tiy[l], L.tiz[l]);
    A.reaction[q] = f;
    A.reaction_torque[q] = Vec3(L.tpx[l], L.tpy[l], L.tpz[l]);
    if constexpr (Law::kTangential) A.sliding[k] = Vec3(L.sx[l], L.sy[l], L.sz[l]);
    if constexpr (Law::kRolling) A.rolling[k] = Vec3(L.rx[l], L.ry[l], L.rz[l]);
    if constexpr (Law::kTorsion) A.torsion[k] = L.to[l];
    elastic += L.elastic[l];
  }
  return elastic;
}

// The pair loop in two passes over a thread's share: the first runs the list, relaxes the springs of
// pairs that separated and lays out the touching ones, kPairLanes to a group (PairLanes); each full
// chunk of groups is evaluated lane-parallel (evaluate_pair_lanes) and its results are added in the
// order the first pass met the contacts, so every sum is what one contact at a time would give
// (evaluate_contact_as in list order), bit for bit.
template <class Law>
double Simulation::pair_forces_as() {
  const size_t n = particles_.size();
  const size_t npairs = neighbors_.partner.size();
  if (reactions_list_ != neighbors_.builds || pair_force_.size() != npairs) {
    pair_force_.assign(npairs, Vec3::Zero());
    pair_torque_j_.assign(npairs, Vec3::Constant(-0.0));
    reactions_list_ = neighbors_.builds;
  }
  const ContactParams cp = params_.contact;
  const ContactConstants kc = contact_k_;
  const double dt = dt_;
  const Vec3 gravity = params_.gravity;
  const PeriodicAxes per = periodic_;
  const bool periodic = per.any();

  Particles& P = particles_;
  const Vec3* __restrict pos = P.position.data();
  const Vec3* __restrict vel = P.velocity.data();
  const Vec3* __restrict omega = P.omega.data();
  const double* __restrict radius = P.radius.data();
  const double* __restrict mass = P.mass.data();
  Vec3* __restrict force = P.force.data();
  Vec3* __restrict torque = P.torque.data();
  NeighborList& NL = neighbors_;
  const uint32_t* __restrict start = NL.start.data();
  const uint32_t* __restrict partner = NL.partner.data();
  uint8_t* __restrict touching = NL.touching.data();
  // A law's spring column exists exactly when the law has that spring (NeighborList::set_springs).
  Vec3* __restrict sliding = Law::kTangential ? NL.sliding.data() : nullptr;
  Vec3* __restrict rolling = Law::kRolling ? NL.rolling.data() : nullptr;
  double* __restrict torsion = Law::kTorsion ? NL.torsion.data() : nullptr;
  Vec3* __restrict reaction = pair_force_.data();
  Vec3* __restrict reaction_torque = pair_torque_j_.data();

  const double* __restrict pair_cost = share_cost_.pair.data();
  auto cost_before = [pair_cost](size_t i) { return pair_cost[i]; };
  if (pair_chunks_.size() < static_cast<size_t>(params_.threads)) pair_chunks_.resize(params_.threads);
  const uint32_t* __restrict rslot = NL.rslot.data();
  const PairArrays A{vel, omega, radius, mass, force, torque, reaction, reaction_torque, sliding, rolling, torsion, rslot};

  size_t contacts = 0;
  double elastic = 0.0;
#pragma omp parallel num_threads(params_.threads) reduction(+ : contacts) reduction(+ : elastic)
  {
    const int part = omp_get_thread_num(), parts = omp_get_num_threads();
    const size_t first = share_begin(n, part, parts, cost_before), last = share_begin(n, part + 1, parts, cost_before);
    PairChunk& C = pair_chunks_[part];
    size_t my_contacts = 0;  // in registers: the reduction's variables live in memory
    double my_elastic = 0.0;
    int used = 0;            // contacts laid out in C
    for (size_t i = first; i < last; ++i) {
      const Vec3 xi = pos[i];
      const double ri = radius[i];
      force[i] = mass[i] * gravity;
      torque[i] = Vec3::Zero();
      const uint32_t end = start[i + 1];
      for (uint32_t k = start[i]; k < end; ++k) {
        const uint32_t j = partner[k];
        const Vec3 d = periodic ? per.wrap_delta(xi - pos[j]) : Vec3(xi - pos[j]);
        const double rs = ri + radius[j];
        const double dist2 = d.squaredNorm();
        // Branch-free: whether a listed pair touches is a coin toss the branch predictor loses.
        // Every entry is written at slot `used`, which only a touching one keeps.
        const bool touches = !(dist2 >= rs * rs);  // a NaN distance touches, and its NaN shows in the forces
        // One branch, on the rare event (`touching[k] && !touches` compiles to a branch on
        // touching[k] first, a coin toss again).
        if (touching[k] & static_cast<uint8_t>(!touches)) {  // the pair separated: its springs relax
          if constexpr (Law::kTangential) sliding[k] = Vec3::Zero();
          if constexpr (Law::kRolling) rolling[k] = Vec3::Zero();
          if constexpr (Law::kTorsion) torsion[k] = 0.0;
          reaction[rslot[k]] = Vec3::Zero();  // and its reaction is neutral again (reactions_list_)
          reaction_torque[rslot[k]] = Vec3::Constant(-0.0);
        }
        touching[k] = touches;
        PairLanes& L = C.lanes[used / kPairLanes];
        const int l = used % kPairLanes;
        C.particle[used] = static_cast<uint32_t>(i);
        C.partner[used] = j;
        C.pair[used] = k;
        L.dx[l] = d[0], L.dy[l] = d[1], L.dz[l] = d[2], L.dist2[l] = dist2;
        used += touches;
        if (used == PairChunk::kContacts) {
          my_contacts += used;
          my_elastic = flush_pair_chunk<Law>(C, used, A, cp, kc, dt, my_elastic);
          used = 0;
        }
      }
    }
    my_contacts += used;
    my_elastic = flush_pair_chunk<Law>(C, used, A, cp, kc, dt, my_elastic);
    contacts += my_contacts;
    elastic += my_elastic;
  }
  pp_contacts_ = contacts;
  return elastic;
}

// The contacts of particle i with the walls that may reach it: forces and torques into f and t,
// the wall's reaction into s.wall_force, contact records where the wall uses them.
template <class Law>
void Simulation::wall_contacts_of(size_t i, uint64_t candidates, const ContactParams& cp, const ContactConstants& kc,
                                  Vec3& f, Vec3& t, WallScratch& s) {
  const Particles& P = particles_;
  const double dt = dt_;
  const size_t nwalls = walls_.size();
  const size_t tracked = std::min(nwalls, WallCandidates::kTracked);
  auto& hist = wall_history_[i];
  auto& next = s.next;
  next.clear();
  const Vec3 xi = P.position[i];
  const double ri = P.radius[i];
  // The candidate walls in ascending order, then the walls past the lists' 64 (a wall the lists
  // leave out cannot reach i before their next rebuild). Visiting the mask's set bits, not testing
  // every wall's, spares a branch that the predictor loses on the particles along the bed's rim.
  const uint64_t tracked_bits = tracked == 64 ? ~uint64_t(0) : (uint64_t(1) << tracked) - 1;
  uint64_t listed = candidates & tracked_bits;
  for (size_t untracked = tracked; listed != 0 || untracked < nwalls;) {
    const size_t w = listed != 0 ? static_cast<size_t>(std::countr_zero(listed)) : untracked++;
    listed &= listed - 1;
    s.touches.clear();
    int64_t previous = -1;  // this particle's feature on wall w at the last step: the search's hint
    for (const WallContactState& h : hist)
      if (h.wall == static_cast<int>(w)) {
        previous = h.feature;
        break;
      }
    walls_[w]->touches_after(xi, ri, previous, s.touches);
    const Pose& pose = walls_[w]->pose();
    for (const WallTouch& c : s.touches) {
      // Follow a patch's history across triangles: the previous contact on this wall whose normal
      // is closest (within 60 degrees) is the same contact.
      ContactHistory h;
      double best = 0.5;
      int match = -1;
      for (size_t m = 0; m < hist.size(); ++m)
        if (hist[m].wall == static_cast<int>(w)) {
          const double cs = hist[m].normal.dot(c.normal);
          if (cs > best) { best = cs; match = static_cast<int>(m); }
        }
      if (match >= 0) { h = hist[match].history; hist[match].wall = -1; }
      ContactGeometry g;
      g.normal = c.normal;
      g.arm_i = ri - c.overlap;  // |c.point - xi|: the closest point lies along -n
      g.arm_partner = 0.0;
      const Vec3 vw = pose.velocity_at(c.point);
      g.rel_velocity = P.velocity[i] - g.arm_i * P.omega[i].cross(c.normal) - vw;
      if (match < 0) {
        // A real approach reaches at most |v_n| dt of overlap in one step; anything deeper is a face
        // that appeared inside the sphere (wear exposed it) and must not push.
        const double reach = std::max(0.0, -g.rel_velocity.dot(c.normal)) * dt;
        h.overlap_offset = std::max(0.0, c.overlap - reach - 1e-9 * ri);
      } else if (c.overlap - h.overlap > 1e-6 * ri) {
        // The same contact: its overlap, the depth of the centre's distance from the surface, grows
        // by at most the centre's travel against the wall, |v - v_wall| dt (the drift moved the
        // centre by exactly v dt; the slack covers the wall's acceleration over the step and the
        // rounding). More is the surface coming at the sphere: a face that removal uncovered under
        // it (the rim of a pocket) or a collapse move. Why: under a loaded sphere such jumps threw
        // it off the 2 mm strip at up to 0.32 m/s (docs/collapse_mode.md, "What throws the sphere").
        // (A growth within the slack alone leaves the offset as it is: the test above spares most
        // contacts the root.)
        const double reach = (P.velocity[i] - vw).norm() * dt * (1.0 + 1e-3) + 1e-6 * ri;
        h.overlap_offset += std::max(0.0, c.overlap - h.overlap - reach);
      }
      h.overlap = c.overlap;
      h.overlap_offset = std::min(h.overlap_offset, c.overlap);  // shrinks as the sphere leaves
      g.overlap = c.overlap - h.overlap_offset;
      if (g.overlap <= 0.0) {
        next.push_back({static_cast<int32_t>(w), feature32(c.feature), c.normal, h});
        continue;
      }
      g.rel_omega = P.omega[i] - pose.angular_velocity;
      g.eff_mass = P.mass[i];
      g.eff_radius = ri;
      const ContactResult r = evaluate_contact_as<Law>(cp, kc, g, dt, springs_of(h));
      f += r.force_i;
      t += r.torque_i;
      s.wall_force[w] -= r.force_i;
      s.wall_torque[w] -= xi.cross(r.force_i) + r.torque_i;
      s.elastic += r.elastic_energy;
      ++s.contacts;
      next.push_back({static_cast<int32_t>(w), feature32(c.feature), c.normal, h});
      if (record_[w]) {
        WallContactRecord wr;
        wr.wall = static_cast<int>(w);
        wr.feature = c.feature;
        wr.particle_id = P.id[i];
        wr.point_body = pose.to_body(c.point);
        wr.normal_body = pose.dir_to_body(c.normal);
        wr.normal_force = r.normal_force;
        wr.tangential_speed = r.tangential_velocity.norm();
        wr.dt = dt;
        s.records.push_back(wr);
      }
    }
  }
  hist.swap(next);
}

namespace {
constexpr size_t kHistoryPrefetch = 8;  // particles ahead: the wall history prefetched in the pass
}  // namespace

// Per particle, in a fixed order: the reactions of the pairs where it is the partner, then its wall
// contacts, then (kick_dt > 0) the second half kick of velocity Verlet, in the same pass.
template <class Law>
void Simulation::particle_pass(double kick_dt, bool cull) {
  const size_t n = particles_.size();
  const size_t nwalls = walls_.size();
  const int nthreads = params_.threads;
  const ContactParams cp = params_.contact;
  // Without the lists every wall is a candidate; walls past the lists' 64 are queried regardless.
  const uint64_t every_wall = nwalls > 0 ? ~uint64_t(0) : 0;
  const bool walls_past_lists = nwalls > WallCandidates::kTracked;
  Particles& P = particles_;
  Vec3* __restrict force = P.force.data();
  Vec3* __restrict torque = P.torque.data();
  Vec3* __restrict vel = P.velocity.data();
  Vec3* __restrict omega = P.omega.data();
  const double* __restrict mass = P.mass.data();
  const double* __restrict inertia = P.inertia.data();
  const uint8_t* __restrict fixed = P.fixed.data();
  const uint32_t* __restrict rstart = neighbors_.rstart.data();
  const Vec3* __restrict reaction = pair_force_.data();
  const Vec3* __restrict reaction_torque = pair_torque_j_.data();
  const double half = 0.5 * kick_dt;
  kick_lin_.resize(n);
  kick_ang_.resize(n);
  double* __restrict kick_lin = kick_lin_.data();
  double* __restrict kick_ang = kick_ang_.data();
  // The threads' records, concatenated in thread order, stay in particle order.
  const double* __restrict pass_cost = share_cost_.pass.data();
  auto cost_before = [pass_cost](size_t i) { return pass_cost[i]; };
#pragma omp parallel num_threads(nthreads)
  {
    const int part = omp_get_thread_num(), parts = omp_get_num_threads();
    WallScratch& s = wall_scratch_[part];
    const size_t first = share_begin(n, part, parts, cost_before), last = share_begin(n, part + 1, parts, cost_before);
    // Made again after the drift's: particles may have been deleted since, and keeping the drift's
    // with a validity rule gained under 1% (measured), not worth the state.
    if (half > 0.0) kick_factors(mass, inertia, half, first, last, kick_lin, kick_ang);
    for (size_t i = first; i < last; ++i) {
      // A wall history is a small allocation of its own: fetch the one a few particles on while
      // this particle's reactions are summed (a prefetch of an empty one's null is harmless).
      if (i + kHistoryPrefetch < last) __builtin_prefetch(wall_history_[i + kHistoryPrefetch].data());
      Vec3 f = force[i];
      Vec3 t = torque[i];
      const uint32_t end = rstart[i + 1];
      for (uint32_t q = rstart[i]; q < end; ++q) {
        // The pair loop left the reactions in reverse-index order (NeighborList::rslot): read in a
        // row, without a test (whether a pair touches is a coin toss for the branch predictor): a
        // pair that does not touch holds +0 force and -0 torque (reactions_list_), which leave
        // every value as it is, zeros and their signs included.
        f -= reaction[q];
        t += reaction_torque[q];
      }
      const uint64_t candidates = cull ? wall_candidates_.mask(i) : every_wall;
      if (candidates != 0 || walls_past_lists || !wall_history_[i].empty())
        wall_contacts_of<Law>(i, candidates, cp, contact_k_, f, t, s);
      force[i] = f;
      torque[i] = t;
      if (half > 0.0 && !fixed[i]) half_kick(vel[i], omega[i], f, t, kick_lin[i], kick_ang[i]);
    }
  }
}

void Simulation::update_share_costs(bool cull) {
  ShareCosts& c = share_cost_;
  const size_t n = particles_.size();
  const int64_t walls_built = cull ? wall_candidates_.builds() : -1;
  if (params_.threads == 1) return;  // one share, [0, n): share_begin reads no cost
  if (c.pair.size() == n + 1 && c.list_builds == neighbors_.builds && c.wall_builds == walls_built) return;
  // Contacts as the neighbour list carried them over from the last force evaluation: a bed's
  // contacts change little between rebuilds.
  const NeighborList& NL = neighbors_;
  std::vector<uint32_t> own(n, 0), reverse(n, 0);
  for (size_t i = 0; i < n; ++i)
    for (uint32_t k = NL.start[i]; k < NL.start[i + 1]; ++k)
      if (NL.touching[k]) { ++own[i]; ++reverse[NL.partner[k]]; }
  const bool walls = !walls_.empty();
  std::vector<double> contact_cost(walls_.size());
  for (size_t w = 0; w < walls_.size(); ++w) contact_cost[w] = kWallContactCost * walls_[w]->contact_cost();
  c.pair.resize(n + 1);
  c.pass.resize(n + 1);
  c.pair[0] = c.pass[0] = 0.0;
  for (size_t i = 0; i < n; ++i) {
    const double pairs = NL.start[i + 1] - NL.start[i], rpairs = NL.rstart[i + 1] - NL.rstart[i];
    const bool listed = cull ? wall_candidates_.mask(i) != 0 : walls;  // without the lists every particle queries
    double wall_cost = listed ? kWallListedCost : 0.0;
    for (const WallContactState& h : wall_history_[i])
      if (h.wall >= 0 && static_cast<size_t>(h.wall) < contact_cost.size()) wall_cost += contact_cost[h.wall];
    c.pair[i + 1] = c.pair[i] + kPairParticleCost + kPairEntryCost * pairs + kPairContactCost * own[i];
    c.pass[i + 1] = c.pass[i] + kPassParticleCost + kPassEntryCost * rpairs + kPassContactCost * reverse[i] + wall_cost;
  }
  c.list_builds = neighbors_.builds;
  c.wall_builds = walls_built;
}

void Simulation::compute_forces(double kick_dt, const Moves* moves) {
  ensure_skin();
  const size_t np = particles_.size();
  if (moves ? neighbors_.needs_rebuild_after(np, moves->list2) : neighbors_.needs_rebuild(particles_, periodic_))
    neighbors_.build(particles_, periodic_);
  const bool cull = params_.wall_candidates && !walls_.empty();
  if (cull && (moves ? wall_candidates_.stale_after(np, walls_, neighbors_.skin, moves->walls2)
                     : wall_candidates_.stale(particles_, periodic_, walls_, neighbors_.skin)))
    wall_candidates_.build(particles_, walls_, neighbors_.skin);
  update_share_costs(cull);

  // 1. Particle pairs, with gravity.
  double elastic = pair_forces();

  // 2. Per particle (particle_pass): pair reactions, wall contacts, the second half kick.
  // Contact records are made only for walls that use them (wear, or per-triangle statistics): a
  // scene that asks for neither pays nothing.
  const size_t nwalls = walls_.size();
  const int nthreads = params_.threads;
  record_.resize(nwalls);
  for (size_t w = 0; w < nwalls; ++w)
    record_[w] = (wear_law_ && walls_[w]->wearable()) || walls_[w]->wants_contact_records();
  // Per-thread scratch lives across steps so its capacity is reused (no allocation per step).
  wall_scratch_.resize(nthreads);
  for (WallScratch& s : wall_scratch_) {
    s.records.clear();
    s.wall_force.assign(nwalls, Vec3::Zero());
    s.wall_torque.assign(nwalls, Vec3::Zero());
    s.elastic = 0.0;
    s.contacts = 0;
  }
  dispatch_law(params_.contact, [&](auto law) { particle_pass<decltype(law)>(kick_dt, cull); });
  size_t wall_contacts = 0;
  wall_force_.assign(nwalls, Vec3::Zero());
  wall_torque_.assign(nwalls, Vec3::Zero());
  wall_records_.clear();
  for (const WallScratch& s : wall_scratch_) {  // thread order: the records stay in particle order
    wall_contacts += s.contacts;
    elastic += s.elastic;
    for (size_t w = 0; w < nwalls; ++w) {
      wall_force_[w] += s.wall_force[w];
      wall_torque_[w] += s.wall_torque[w];
    }
    wall_records_.insert(wall_records_.end(), s.records.begin(), s.records.end());
  }
  wall_contacts_ = wall_contacts;
  elastic_energy_ = elastic;
  forces_valid_ = true;
}

void Simulation::deliver_contacts() {
  for (const WallContactRecord& c : wall_records_) {
    Wall& wall = *walls_[c.wall];
    if (wall.wants_contact_records()) wall.record_contact(c);
    if (!wear_law_ || !wall.wearable()) continue;
    const double q = wear_law_->debris_volume(c);
    if (q <= 0) continue;
    total_debris_ += q;
    wall.deposit(c, q);
  }
}

void Simulation::step() {
  omp_set_num_threads(params_.threads);
  ensure_time_step();
  if (!forces_valid_) {
    for (auto& w : walls_) w->set_time(time_);
    compute_forces(0.0);
  }
  insert_particles();
  const double dt = dt_;
  auto& P = particles_;
  const size_t n = P.size();
  // Velocity Verlet (Allen & Tildesley 1987, eq. 3.19): half kick, drift ...
  Vec3* __restrict x = P.position.data();
  Vec3* __restrict v = P.velocity.data();
  Vec3* __restrict w = P.omega.data();
  const Vec3* __restrict f = P.force.data();
  const Vec3* __restrict t = P.torque.data();
  const double* __restrict mass = P.mass.data();
  const double* __restrict inertia = P.inertia.data();
  const uint8_t* __restrict fixed = P.fixed.data();
  const PeriodicAxes per = periodic_;
  const bool wrap = per.any();
  // The same pass measures every particle's move since the neighbour list's and the wall lists'
  // builds, which compute_forces would otherwise read in two more passes: the largest squared
  // moves decide the rebuilds exactly as those passes would (NaN moves, which never exceed a
  // limit there, are skipped here). Deletions and insertions invalidate the lists themselves.
  const Vec3* __restrict ref_list = neighbors_.reference_positions(n);
  const Vec3* __restrict ref_walls =
      params_.wall_candidates && !walls_.empty() ? wall_candidates_.reference_positions(n) : nullptr;
  double list2 = 0.0, walls2 = 0.0;
  kick_lin_.resize(n);
  kick_ang_.resize(n);
  double* __restrict kick_lin = kick_lin_.data();
  double* __restrict kick_ang = kick_ang_.data();
#pragma omp parallel reduction(max : list2) reduction(max : walls2)
  {
    // Each thread kicks the particles it made the factors of (the same static share).
    const int part = omp_get_thread_num(), parts = omp_get_num_threads();
    const size_t first = n * part / parts, last = n * (part + 1) / parts;
    kick_factors(mass, inertia, 0.5 * dt, first, last, kick_lin, kick_ang);
    for (size_t i = first; i < last; ++i) {
      if (!fixed[i]) {
        half_kick(v[i], w[i], f[i], t[i], kick_lin[i], kick_ang[i]);
        x[i] += dt * v[i];
        if (wrap) per.wrap_position(x[i]);
      }
      if (ref_list) {
        const double d2 = (wrap ? per.wrap_delta(x[i] - ref_list[i]) : Vec3(x[i] - ref_list[i])).squaredNorm();
        if (d2 > list2) list2 = d2;
      }
      if (ref_walls) {
        const double d2 = (wrap ? per.wrap_delta(x[i] - ref_walls[i]) : Vec3(x[i] - ref_walls[i])).squaredNorm();
        if (d2 > walls2) walls2 = d2;
      }
    }
  }
  const Moves moves{list2, walls2};
  delete_particles();
  time_ = static_cast<double>(step_ + 1) * dt;  // no accumulated rounding in the clock
  for (auto& w : walls_) w->set_time(time_);
  compute_forces(dt, &moves);  // ... and the second half kick with the new forces, in the same pass
  ++step_;
  deliver_contacts();
  for (auto& w : walls_) w->end_step(time_, step_);
}

void Simulation::run_steps(int64_t count) {
  for (int64_t s = 0; s < count; ++s) step();
}

void Simulation::run_until(double t_end) {
  ensure_time_step();
  while (time_ + 0.5 * dt_ < t_end) step();
}

size_t Simulation::particle_contact_count() const { return pp_contacts_; }

StepStats Simulation::stats() const {
  StepStats s;
  s.time = time_;
  s.step = step_;
  s.particles = particles_.size();
  double ke = 0, pe = 0;
  for (size_t i = 0; i < particles_.size(); ++i) {
    ke += 0.5 * particles_.mass[i] * particles_.velocity[i].squaredNorm() +
          0.5 * particles_.inertia[i] * particles_.omega[i].squaredNorm();
    pe -= particles_.mass[i] * params_.gravity.dot(particles_.position[i]);
  }
  s.kinetic_energy = ke;
  s.potential_energy = pe;
  s.elastic_energy = elastic_energy_;
  s.particle_contacts = pp_contacts_;
  s.wall_contacts = wall_contacts_;
  s.total_debris_m3 = total_debris_;
  s.deleted_particles = deleted_;
  return s;
}

// Listed once for save and load; the per-particle wall histories, inserters and walls follow, each
// count checked against the scene on load.
template <class Self, class V>
void Simulation::state_fields(Self& s, V& v) {
  v(s.dt_, s.time_, s.step_, s.total_debris_, s.deleted_, s.pp_contacts_, s.wall_contacts_, s.elastic_energy_,
    s.forces_valid_, s.particles_, s.neighbors_);
}

std::vector<char> Simulation::save_state() const {
  StateWriter w;
  w.tag("tetwear-simulation-v2");  // v2: ContactHistory::overlap
  state_fields(*this, w);
  w.put<uint64_t>(wall_history_.size());
  for (const auto& h : wall_history_) w.put_vector(h);
  w.put<uint64_t>(inserters_.size());
  for (const auto& ins : inserters_) ins.save_state(w);
  w.put<uint64_t>(walls_.size());
  for (const auto& wall : walls_) {
    w.put_string(wall->kind());
    wall->save_state(w);
  }
  return w.data();
}

void Simulation::load_state(const std::vector<char>& bytes) {
  StateReader r(bytes.data(), bytes.size());
  r.expect_tag("tetwear-simulation-v2");
  state_fields(*this, r);
  wall_candidates_.invalidate();  // not state: rebuilt at the next force evaluation
  share_cost_.list_builds = -1;   // nor the threads' shares
  reactions_list_ = -1;           // nor the reaction columns
  const auto nh = r.get<uint64_t>();
  if (nh != particles_.size()) throw std::runtime_error("checkpoint is corrupt: wall history count");
  wall_history_.resize(nh);
  for (auto& h : wall_history_) r.get_vector(h);
  const auto ni = r.get<uint64_t>();
  if (ni != inserters_.size())
    throw std::runtime_error("checkpoint does not match the scene: it has " + std::to_string(ni) +
                             " inserters, the scene " + std::to_string(inserters_.size()));
  for (auto& ins : inserters_) ins.load_state(r);
  const auto nw = r.get<uint64_t>();
  if (nw != walls_.size())
    throw std::runtime_error("checkpoint does not match the scene: it has " + std::to_string(nw) +
                             " walls, the scene " + std::to_string(walls_.size()));
  for (auto& wall : walls_) {
    const auto kind = r.get_string();
    if (kind != wall->kind())
      throw std::runtime_error("checkpoint does not match the scene: wall kind '" + kind + "' vs '" + wall->kind() + "'");
    wall->load_state(r);
    wall->set_time(time_);
  }
  if (!r.at_end()) throw std::runtime_error("checkpoint has trailing data: it does not match the scene");
}

}  // namespace tw
