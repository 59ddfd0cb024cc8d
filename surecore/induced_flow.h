// Pose-depth-induced flow (paper Eq. 1, sure-map-method.md §1) and the in-image overlap used by the keyframe
// motion check (§5, sigma-head.md §3 "Motion check").
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "surecore/camera.h"

namespace sure::core {

// Eq. (1): f(u) = π(K_prev · prev_T_cur · D(u) K_cur^{-1} [u, v, 1]) − u. Returns false (flow untouched) when
// the point lands behind the previous camera (z ≤ 1e-6) or the inputs are not finite. Optional Jacobians of
// the flow with respect to the translation of prev_T_cur and to the depth D(u).
bool InducedFlow(const Pinhole& K_cur, const Pinhole& K_prev, const Eigen::Isometry3d& prev_T_cur, double u,
                 double v, double depth, Eigen::Vector2d* flow,
                 Eigen::Matrix<double, 2, 3>* d_flow_d_t = nullptr,
                 Eigen::Vector2d* d_flow_d_depth = nullptr);

struct FlowStats {
  int samples = 0;          // pixels with a valid depth on the sample grid
  int valid = 0;            // ... whose projection is in front of the reference camera and inside its image
  double mean_flow = 0.0;   // mean |f| over the valid projections [px]
  double overlap = 0.0;     // valid / samples (0 when there are no samples)
  bool ok = false;          // samples ≥ min_samples and valid > 0
  const char* reason = "";  // why !ok
};

// Mean induced flow from `cur` to a reference frame over pixels (stride/2 + k·stride), depths in (lo, hi);
// the projection is valid when z > 1e-6 and it lands in [0, w−1] × [0, h−1] of the reference image (of size
// ref_w × ref_h). No allocation.
FlowStats MeanInducedFlow(const DepthMap& cur, const Pinhole& K_cur, const Pinhole& K_ref, int ref_w,
                          int ref_h, const Eigen::Isometry3d& ref_T_cur, int stride, double min_depth,
                          double max_depth, int min_samples);

}  // namespace sure::core
