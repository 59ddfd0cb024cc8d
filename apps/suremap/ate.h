// ATE-RMSE of a trajectory against ground truth (sure-map-method.md §7): Umeyama alignment of the camera
// positions (evo's algorithm), Sim(3) (evo -as) or SE(3) (evo -a), RMSE of the aligned positions. The
// SURE-Map runner excludes frame 0. TUM association: for each stamp of the shorter trajectory the nearest
// stamp of the longer one, accepted within `max_dt`. Adapter note: surecore's eval_ate (helper cB) was not
// there when this was written.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <vector>

namespace sure::app {

struct AteResult {
  bool ok = false;
  int pairs = 0;
  double rmse = 0.0;   // [m]
  double scale = 1.0;  // Umeyama scale (1 for SE(3))
};

AteResult AteRmse(const std::vector<Eigen::Vector3d>& est, const std::vector<Eigen::Vector3d>& gt, bool sim3);

// Pairs est with gt by stamp, drops pairs whose est stamp is < first_stamp, and aligns.
AteResult AteRmseStamped(const std::vector<double>& est_stamps, const std::vector<Eigen::Isometry3d>& est,
                         const std::vector<double>& gt_stamps, const std::vector<Eigen::Isometry3d>& gt,
                         bool sim3, double first_stamp, double max_dt = 0.01);

}  // namespace sure::app
