#pragma once
// Removal mode: a tet goes when the debris booked on it reaches its volume; the excess is carried
// to the live tets behind it along its wear direction (the wall's cascade and carry rule). All its
// state is the wall's shared accumulators, so the strategy itself holds nothing.
#include "wear_strategy.h"

namespace tw {

class RemovalStrategy final : public WearStrategy {
 public:
  explicit RemovalStrategy(TetWall& wall) : w_(wall) {}
  bool deposit(int, double, const Vec3&) override { return false; }
  bool receive_carried(int, int, double, const Vec3&) override { return false; }
  bool idle() const override;
  void update(double time) override;

 private:
  TetWall& w_;
};

}  // namespace tw
