// Absolute trajectory error as evo computes it (§7; evo/core/geometry.py, sync.py, metrics.py APE
// translation):
//   Umeyama on positions: μx, μy; σx² = mean ‖x − μx‖²; Σxy = mean (y − μy)(x − μx)ᵀ = U D Vᵀ;
//   S = I, S33 = −1 if det U det V < 0; R = U S Vᵀ; c = tr(D S) / σx² (Sim(3)) or 1 (SE(3)); t = μy − c R μx.
//   e_k = ‖c R x_k + t − y_k‖; RMSE, mean, median, std (population), min, max, SSE over the e_k.
// TUM association (evo's matching_time_indices): for every stamp of the SHORTER trajectory (the estimate when
// both have the same length) the nearest stamp of the longer one (first on ties), kept if |Δt| ≤ max_diff
// (0.01 s); a long-side pose may be matched more than once, exactly as in evo.
#pragma once

#include <Eigen/Core>
#include <vector>

#include "surecore/io/trajectory_io.h"
#include "surecore/status.h"

namespace sure::core {

enum class Alignment { kNone, kSE3, kSim3 };
Status ParseAlignment(const std::string& name, Alignment* align);  // "none" | "se3" | "sim3"

struct UmeyamaResult {
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  Eigen::Vector3d t = Eigen::Vector3d::Zero();
  double scale = 1.0;
};

// Least-squares y ≈ c R x + t over columns of x, y (3×n). Fails on shape mismatch, n < 2 or a degenerate
// covariance (fewer than 2 singular values above machine epsilon, as evo).
Status UmeyamaAlignment(const Eigen::Matrix3Xd& x, const Eigen::Matrix3Xd& y, bool with_scale,
                        UmeyamaResult* out);

struct ErrorStats {
  double rmse = 0, mean = 0, median = 0, std = 0, min = 0, max = 0, sse = 0;
  int count = 0;
};
ErrorStats ComputeErrorStats(const std::vector<double>& errors);  // median: mean of the middle two for even n

struct Association {
  std::vector<int> ref_index, est_index;  // pairs, in the order of the shorter trajectory
};
Association AssociateTimestamps(const std::vector<double>& ref_stamps, const std::vector<double>& est_stamps,
                                double max_diff = 0.01, double est_offset = 0.0);

struct AteOptions {
  Alignment align = Alignment::kSim3;
  bool skip_first = false;  // drop the first associated pair (SURE-Map's runner excludes frame 0)
  double max_diff = 0.01;   // TUM association tolerance [s]
  double est_offset = 0.0;  // added to the estimate's stamps before association [s]
};

struct AteResult {
  ErrorStats stats;
  UmeyamaResult alignment;
  int pairs = 0;               // pairs used (after skip_first)
  int max_pairs = 0;           // poses of the shorter trajectory (association) or of either (no stamps)
  std::vector<double> errors;  // e_k per pair
};

// Stamped trajectories (both) are associated; otherwise both must have the same number of poses.
Status ComputeAte(const Trajectory& est, const Trajectory& ref, const AteOptions& options, AteResult* out);
// Same on bare positions (already paired).
Status ComputeAtePositions(const Eigen::Matrix3Xd& est, const Eigen::Matrix3Xd& ref, Alignment align,
                           AteResult* out);

}  // namespace sure::core
