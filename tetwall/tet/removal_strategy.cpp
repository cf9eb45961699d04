// Removal mode (see removal_strategy.h) and the choice of strategy from the wall's mode.
#include "removal_strategy.h"

#include <vector>

#include "collapse_strategy.h"
#include "tet_wall.h"

namespace tw {

bool RemovalStrategy::idle() const { return w_.overfull_.empty(); }

void RemovalStrategy::update(double time) {
  std::vector<int> doomed;
  w_.cascade(doomed);
  w_.finalize(time, doomed);
}

std::unique_ptr<WearStrategy> make_wear_strategy(TetWallMode mode, TetWall& wall) {
  if (mode == TetWallMode::collapse) return std::make_unique<CollapseStrategy>(wall);
  return std::make_unique<RemovalStrategy>(wall);
}

}  // namespace tw
