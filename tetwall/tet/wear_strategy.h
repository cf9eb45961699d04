#pragma once
// How a tetrahedral wall turns the debris it received into lost material: one strategy per
// TetWallMode, chosen once when the wall is built and owned by it.
//
// The wall keeps what both modes share: the mesh, the exposed surface, the per-tet debris
// accumulators and the removal cascade with its carry rule, the topology (components, fragments,
// holes) and the debris balance. A strategy keeps only its own state and decides
//  - where a deposit on a wearable face goes (removal: the owning tet's accumulator; collapse: the
//    face's pending debris, later turned into node motion),
//  - where debris carried across a face onto a live tet goes (the same choice),
//  - what an update does with what accumulated.
#include <memory>

#include "core/state_io.h"
#include "core/vec.h"

namespace tw {

class TetWall;
struct CompensatedSum;
struct TetWallStats;
enum class TetWallMode : int;

class WearStrategy {
 public:
  virtual ~WearStrategy() = default;
  // Debris q on exposed face `slot` (4 * tet + local face, not nowear) with its debris-weighted
  // inward direction; false: the wall books it on the owning tet's accumulator.
  virtual bool deposit(int slot, double q, const Vec3& wear_dir) = 0;
  // Debris `share` carried along u from removed tet `from` onto live, not removed tet nb; false:
  // the wall books it on nb's accumulator.
  virtual bool receive_carried(int nb, int from, double share, const Vec3& u) = 0;
  // True when an update would change nothing (the wall then skips it in O(1)).
  virtual bool idle() const = 0;
  virtual void update(double time) = 0;
  // Debris held on tet t outside its accumulator, added term by term to `held`; take_ also clears it.
  virtual void add_pending_of(int t, double& held) const {}
  virtual void take_pending_of(int t, double& held) {}
  // All such debris (and what the strategy owes), into the balance's held term.
  virtual void add_held(CompensatedSum& held) const {}
  virtual void add_stats(TetWallStats& s) const {}
  // The strategy's own checkpointed state (the wall writes its shared state around it).
  virtual void save_state(StateWriter& w) const {}
  virtual void load_state(StateReader& r) {}
};

std::unique_ptr<WearStrategy> make_wear_strategy(TetWallMode mode, TetWall& wall);

}  // namespace tw
