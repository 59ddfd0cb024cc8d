#include "surecore/consistency_uncertainty.h"

#include <cmath>

namespace sure::core {

void ConsistencyLogVariance(const std::vector<float>& cur, const Pinhole& K_cur,
                            const std::vector<float>& prev, const Pinhole& K_prev, int w, int h,
                            const Eigen::Isometry3d& prev_T_cur, std::vector<float>* log_var) {
  const size_t n = static_cast<size_t>(w) * h;
  const float bad = std::log(1e4f);
  log_var->assign(n, prev.size() == n ? bad : 0.0f);
  if (prev.size() != n || cur.size() != n) return;
  const Eigen::Matrix3d R = prev_T_cur.linear();
  const Eigen::Vector3d t = prev_T_cur.translation();
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const size_t i = static_cast<size_t>(y) * w + x;
      const float z = cur[i];
      if (!(std::isfinite(z) && z > 0)) continue;
      const Eigen::Vector3d X = R * K_cur.Unproject(x, y, z) + t;
      if (X.z() <= 1e-6) continue;
      const Eigen::Vector2d uv = K_prev.Project(X);
      const int u = static_cast<int>(std::lround(uv.x())), v = static_cast<int>(std::lround(uv.y()));
      if (u < 0 || v < 0 || u >= w || v >= h) continue;
      const float zp = prev[static_cast<size_t>(v) * w + u];
      if (!(std::isfinite(zp) && zp > 0)) continue;
      const double e = std::abs(zp - X.z()) / X.z();
      (*log_var)[i] = static_cast<float>(std::log1p((e / 0.01) * (e / 0.01)));
    }
}

void ConsistencyStream::Next(const std::vector<float>& depth, const Pinhole& K, int w, int h,
                             const Eigen::Isometry3d& world_T_cam, std::vector<float>* log_var) {
  ConsistencyLogVariance(depth, K, prev_depth_, prev_K_, w, h, prev_pose_.inverse() * world_T_cam, log_var);
  prev_depth_ = depth;
  prev_K_ = K;
  prev_pose_ = world_T_cam;
}

}  // namespace sure::core
