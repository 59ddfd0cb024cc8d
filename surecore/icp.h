// Model-free point-to-plane ICP between two frames' depth maps (§6 verification without the backbone): the
// relative rigid motion target_T_source that puts the source frame's points on the target frame's surface.
//   association: projective (source point → target pixel with the current estimate), gated by point distance
//   and
//                normal compatibility; organised normals from central differences of the back-projected depth
//   residual:    r = n_t · (T p_s − q_t);  Huber weights with δ = huber_delta
//   update:      T ← exp(δξ) T, δξ = (ρ, ω) from J = [n_tᵀ, (T p_s × n_t)ᵀ]  (6×6 normal equations); with
//                estimate_scale a Sim(3) T, δξ = (ρ, ω, σ), J = [n_tᵀ, (T p_s × n_t)ᵀ, n_t · T p_s] (7×7)
//   schedule:    coarse to fine over pixel strides finest_stride · 2^k, the association gate halving per
//   level
// Quality for verification: inliers (|r| ≤ 2δ at the final estimate, finest level), their fraction of the
// valid source samples, their RMSE, and the smallest eigenvalue of the normalised Hessian (degenerate
// geometry).
#pragma once

#include <Eigen/Geometry>
#include <string>

#include "surecore/camera.h"
#include "surecore/config.h"

namespace sure::core {

struct IcpResult {
  bool converged = false;  // a finite estimate with enough support (see message otherwise)
  Eigen::Isometry3d target_T_source = Eigen::Isometry3d::Identity();
  double scale = 1.0;  // with estimate_scale: target point ≈ R (scale · source point) + t
  int iterations = 0;
  int inliers = 0;
  int samples = 0;       // source samples at the finest level (valid or not)
  int valid_source = 0;  // valid source samples at the finest level
  double inlier_ratio = 0.0;
  double rmse = 0.0;            // point-to-plane RMSE of the inliers [depth units]
  double min_eigenvalue = 0.0;  // of H / inliers (rotation part scaled by the mean depth²)
  std::string message;
};

IcpResult PointToPlaneIcp(const DepthMap& source, const Pinhole& K_source, const DepthMap& target,
                          const Pinhole& K_target, const Eigen::Isometry3d& target_T_source_init,
                          const IcpConfig& config, double scale_init = 1.0);

}  // namespace sure::core
