// `--uncertainty consistency`: a model-free stand-in for the σ head when the model has none. Each pixel of
// the current frame is moved into the previous frame with the raw poses and its depth; the relative
// disagreement e = |D_prev(π(X)) − X.z| / X.z with the previous frame's depth (nearest sample) becomes a flow
// variance σ² = 1 + (e / 0.01)² px² (1 % depth disagreement ~ 1 px), the same for u and v. Pixels that leave
// the image or have no valid depth get σ² = 1e4 px²; frame 0 (no previous frame) gets σ² = 1 px².
#pragma once

#include <Eigen/Geometry>
#include <vector>

#include "surecore/camera.h"

namespace sure::core {

// log σ² (u and v maps equal) of `cur` against `prev`; prev may be empty (frame 0).
void ConsistencyLogVariance(const std::vector<float>& cur, const Pinhole& K_cur,
                            const std::vector<float>& prev, const Pinhole& K_prev, int w, int h,
                            const Eigen::Isometry3d& prev_T_cur, std::vector<float>* log_var);

// The same over a stream: keeps the previous frame (its depth, intrinsics and c2w pose), so each frame's
// log σ² is taken against the one before it (the first frame's against none).
class ConsistencyStream {
 public:
  void Next(const std::vector<float>& depth, const Pinhole& K, int w, int h,
            const Eigen::Isometry3d& world_T_cam, std::vector<float>* log_var);

 private:
  std::vector<float> prev_depth_;
  Pinhole prev_K_;
  Eigen::Isometry3d prev_pose_ = Eigen::Isometry3d::Identity();
};

}  // namespace sure::core
