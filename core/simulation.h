#pragma once
// One simulation object with explicit stepping. A scene is composed by adding particles, walls and
// boundaries; nothing is subclassed per case. Data flows one way each step:
//   insert -> half kick -> drift -> wrap/delete -> neighbour lists -> forces -> half kick -> wear
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "boundaries.h"
#include "contact_laws.h"
#include "pair_lanes.h"
#include "neighbor_list.h"
#include "particles.h"
#include "wall.h"
#include "wall_candidates.h"
#include "wear.h"

namespace tw {

struct SimulationParams {
  double dt_s = 0.0;                  // 0: default = kDefaultDtFraction x collision time
  Vec3 gravity = Vec3(0, 0, -9.81);   // m/s^2
  ContactParams contact;
  double skin_m = 0.0;                // neighbour-list skin; 0: 0.2 * smallest expected radius
  int threads = 1;
  // Per-particle lists of the walls that may touch it (wall_candidates.h): the same forces bit for
  // bit, without querying far walls every step. Off only to check that claim.
  bool wall_candidates = true;
};

struct StepStats {
  double time = 0.0;
  int64_t step = 0;
  size_t particles = 0;
  double kinetic_energy = 0.0;      // J, translational + rotational
  double potential_energy = 0.0;    // J, gravitational (relative to the origin)
  double elastic_energy = 0.0;      // J, stored in contact springs at the last force evaluation
  size_t particle_contacts = 0;
  size_t wall_contacts = 0;
  double total_debris_m3 = 0.0;     // summed wear-law output since t = 0
  size_t deleted_particles = 0;
};

class Simulation {
 public:
  explicit Simulation(SimulationParams params);

  // --- composition -----------------------------------------------------------------------------
  Particles& particles() { return particles_; }
  const Particles& particles() const { return particles_; }
  size_t add_particle(const Vec3& x, double radius, double density, const Vec3& v = Vec3::Zero());
  int add_wall(std::shared_ptr<Wall> wall);      // returns its index
  const std::vector<std::shared_ptr<Wall>>& walls() const { return walls_; }
  void add_inserter(const BoxInserter& ins) { inserters_.push_back(ins); }
  void add_deletion(const DeletionHalfSpace& d) { deletions_.push_back(d); }
  void set_periodic(int axis, double lo, double hi);
  const PeriodicAxes& periodic() const { return periodic_; }
  void set_wear_law(std::shared_ptr<WearLaw> law) { wear_law_ = std::move(law); }
  const WearLaw* wear_law() const { return wear_law_.get(); }

  // --- stepping --------------------------------------------------------------------------------
  void step();
  void run_steps(int64_t count);
  void run_until(double t_end);
  double time() const { return time_; }
  int64_t step_count() const { return step_; }
  double dt() const { return dt_; }
  const SimulationParams& params() const { return params_; }
  // Collision time of a pair of the given radius and density (for choosing dt).
  double collision_time_for(double radius, double density) const;
  void set_threads(int n);

  // --- results ---------------------------------------------------------------------------------
  StepStats stats() const;
  const std::vector<WallContactRecord>& wall_contacts() const { return wall_records_; }
  // Total force the particles exert on wall w at the last force evaluation (N, world frame).
  Vec3 wall_force(int w) const { return wall_force_.at(w); }
  // Total torque the particles exert on wall w about the world origin at the last force evaluation
  // (N m, world frame): minus the sum over its contacts of x_i x F_i + tau_i, x_i the particle's
  // (wrapped) centre, F_i and tau_i (about x_i) what the contact does to the particle. Its
  // component along a rotating wall's axis through the origin, times the angular speed, is the
  // power the wall puts into the particles (a mill's net power draw).
  Vec3 wall_torque(int w) const { return wall_torque_.at(w); }
  size_t particle_contact_count() const;
  double total_debris() const { return total_debris_; }
  size_t deleted_particles() const { return deleted_; }
  int64_t neighbors_builds() const { return neighbors_.builds; }
  int64_t wall_candidate_builds() const { return wall_candidates_.builds(); }

  // --- checkpoint ------------------------------------------------------------------------------
  std::vector<char> save_state() const;
  void load_state(const std::vector<char>& bytes);

 private:
  template <class Self, class V>
  static void state_fields(Self& s, V& v);  // the engine's own checkpointed fields (simulation.cpp)
  // Forces and torques of every contact; with kick_dt > 0 also the second half kick of velocity
  // Verlet over kick_dt, in the same pass over the particles.
  // moves: the largest squared moves since the lists' builds, measured by the drift (null: measure).
  struct Moves {
    double list2 = 0.0, walls2 = 0.0;
  };
  void compute_forces(double kick_dt, const Moves* moves = nullptr);
  double pair_forces();      // particle pairs and gravity into force/torque; returns elastic energy (J)
  // The loops of pair_forces and compute_forces, instantiated per contact-law shape (dispatch_law).
  template <class Law>
  double pair_forces_as();
  template <class Law>
  void particle_pass(double kick_dt, bool cull);
  void deliver_contacts();  // contact records to the walls that use them, debris to wearable walls
  void insert_particles();
  void delete_particles();
  bool overlaps_anything(const Vec3& x, double r, const std::vector<uint32_t>& near) const;
  double smallest_collision_time() const;
  void ensure_time_step();
  void ensure_skin();

  SimulationParams params_;
  double dt_ = 0.0;
  double time_ = 0.0;
  int64_t step_ = 0;
  Particles particles_;
  NeighborList neighbors_;
  WallCandidates wall_candidates_;   // walls each particle may touch until the next rebuild
  PeriodicAxes periodic_;
  std::vector<std::shared_ptr<Wall>> walls_;
  std::vector<BoxInserter> inserters_;
  std::vector<DeletionHalfSpace> deletions_;
  std::shared_ptr<WearLaw> wear_law_;

  // Wall contact histories, one small list per particle (kept in particle order).
  struct WallContactState {  // plain data: stored bit for bit in checkpoints
    int32_t wall;
    int32_t feature = -1; // the wall's feature it touched at the last step (-1: out of int32's
                          // range), a hint for the next step's search (Wall::touches_after)
    Vec3 normal;          // world normal at the last step, to follow a patch across triangles
    ContactHistory history;
  };
  static_assert(sizeof(WallContactState) == 8 + sizeof(Vec3) + sizeof(ContactHistory),
                "WallContactState is written as raw bytes: keep it padding-free");
  std::vector<std::vector<WallContactState>> wall_history_;
  std::vector<WallContactRecord> wall_records_;   // this step's wall contacts, particle order
  double total_debris_ = 0.0;
  size_t deleted_ = 0;
  size_t pp_contacts_ = 0;
  size_t wall_contacts_ = 0;
  double elastic_energy_ = 0.0;
  bool forces_valid_ = false;
  std::vector<Vec3> wall_force_;
  std::vector<Vec3> wall_torque_;    // about the world origin, gathered with wall_force_
  // Per-pair reactions of the last force evaluation, in the reverse index's order (slot
  // NeighborList::rslot[k] of pair k): the force on i (minus it on j) and the torque on j, gathered
  // by j after the pair loop.
  std::vector<Vec3> pair_force_, pair_torque_j_;
  // The neighbour-list build the reaction columns are laid out for (-1: none, or a checkpoint was
  // loaded). Between builds a pair that does not touch holds the neutral reaction, +0 force and -0
  // torque, which the partner's gather adds without a test: the pair loop writes the touching
  // pairs' reactions and puts a separating pair's back to neutral.
  int64_t reactions_list_ = -1;
  std::vector<double> kick_lin_, kick_ang_;  // per particle, half_dt / m and half_dt / I (not state)
  // Per-thread scratch of the lane-parallel pair loop (not state).
  std::vector<PairChunk> pair_chunks_;
  // Per-thread scratch of the wall contacts (not state).
  struct WallScratch {
    std::vector<WallTouch> touches;
    std::vector<WallContactState> next;
    std::vector<WallContactRecord> records;  // this thread's records, in particle order
    std::vector<Vec3> wall_force;            // per wall
    std::vector<Vec3> wall_torque;           // per wall, about the world origin
    double elastic = 0.0;
    size_t contacts = 0;
  };
  std::vector<WallScratch> wall_scratch_;
  std::vector<uint8_t> record_;              // per wall: make contact records this step
  ContactConstants contact_k_;               // of params_.contact, computed once
  // The estimated cost of particles [0, i) in the pair loop and in the particle pass, by which
  // their threads' shares are cut (not state: recomputed at each list build; no result depends on
  // the shares). Unused with one thread.
  struct ShareCosts {
    std::vector<double> pair, pass;
    int64_t list_builds = -1, wall_builds = -1;  // the lists' build counts they were made for
  };
  ShareCosts share_cost_;
  void update_share_costs(bool cull);
  template <class Law>
  void wall_contacts_of(size_t i, uint64_t candidates, const ContactParams& cp, const ContactConstants& kc, Vec3& f,
                        Vec3& t, WallScratch& s);
};

}  // namespace tw
