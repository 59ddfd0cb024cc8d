// Test helper: Sim(3)-aligned ATE-RMSE of pose positions through surecore/eval/eval_ate.h (evo's Umeyama).
#pragma once

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <vector>

#include "surecore/eval/eval_ate.h"

namespace sure::test {

// RMSE of c R x + t − y after the Sim(3) fit of est (x) onto ref (y), frames [first, n); NaN when the
// alignment fails (fewer than 3 frames or a degenerate trajectory).
inline double AteSim3(const std::vector<Eigen::Isometry3d>& est, const std::vector<Eigen::Isometry3d>& ref,
                      int first = 0) {
  const int n = static_cast<int>(std::min(est.size(), ref.size())) - first;
  if (n < 3) return NAN;
  Eigen::Matrix3Xd x(3, n), y(3, n);
  for (int i = 0; i < n; ++i) {
    x.col(i) = est[first + i].translation();
    y.col(i) = ref[first + i].translation();
  }
  sure::core::AteResult r;
  if (!sure::core::ComputeAtePositions(x, y, sure::core::Alignment::kSim3, &r).ok()) return NAN;
  return r.stats.rmse;
}

}  // namespace sure::test
