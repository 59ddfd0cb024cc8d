#include "surecore/induced_flow.h"

#include <cmath>

namespace sure::core {

bool InducedFlow(const Pinhole& K_cur, const Pinhole& K_prev, const Eigen::Isometry3d& prev_T_cur, double u,
                 double v, double depth, Eigen::Vector2d* flow, Eigen::Matrix<double, 2, 3>* d_flow_d_t,
                 Eigen::Vector2d* d_flow_d_depth) {
  if (!std::isfinite(u) || !std::isfinite(v) || !std::isfinite(depth)) return false;
  const Eigen::Vector3d ray = K_cur.Unproject(u, v, 1.0);
  const Eigen::Vector3d p_prev = prev_T_cur.linear() * (depth * ray) + prev_T_cur.translation();  // Eq. (1)
  if (!(p_prev.z() > 1e-6) || !p_prev.allFinite()) return false;
  const Eigen::Vector2d uv_prev = K_prev.Project(p_prev);
  *flow = uv_prev - Eigen::Vector2d(u, v);
  if (d_flow_d_t || d_flow_d_depth) {
    // d π(K p) / d p for p = (x, y, z).
    const double iz = 1.0 / p_prev.z();
    Eigen::Matrix<double, 2, 3> d_uv_d_p;
    d_uv_d_p << K_prev.fx * iz, 0.0, -K_prev.fx * p_prev.x() * iz * iz,  //
        0.0, K_prev.fy * iz, -K_prev.fy * p_prev.y() * iz * iz;
    if (d_flow_d_t) *d_flow_d_t = d_uv_d_p;  // d p / d t = I
    if (d_flow_d_depth) *d_flow_d_depth = d_uv_d_p * (prev_T_cur.linear() * ray);
  }
  return true;
}

FlowStats MeanInducedFlow(const DepthMap& cur, const Pinhole& K_cur, const Pinhole& K_ref, int ref_w,
                          int ref_h, const Eigen::Isometry3d& ref_T_cur, int stride, double min_depth,
                          double max_depth, int min_samples) {
  FlowStats s;
  if (cur.empty() || stride <= 0 || ref_w <= 0 || ref_h <= 0) {
    s.reason = "empty depth map or bad stride";
    return s;
  }
  if (!ref_T_cur.matrix().allFinite()) {
    s.reason = "non-finite pose";
    return s;
  }
  const Eigen::Matrix3d R = ref_T_cur.linear();
  const Eigen::Vector3d t = ref_T_cur.translation();
  double sum = 0.0;
  for (int y = stride / 2; y < cur.h; y += stride) {
    for (int x = stride / 2; x < cur.w; x += stride) {
      const float d = cur.at(x, y);
      if (!ValidDepth(d, min_depth, max_depth)) continue;
      ++s.samples;
      const Eigen::Vector3d p = R * K_cur.Unproject(x, y, d) + t;
      if (!(p.z() > 1e-6)) continue;
      const Eigen::Vector2d q = K_ref.Project(p);
      if (!(q.x() >= 0.0 && q.x() <= ref_w - 1 && q.y() >= 0.0 && q.y() <= ref_h - 1)) continue;
      ++s.valid;
      sum += (q - Eigen::Vector2d(x, y)).norm();
    }
  }
  if (s.samples < min_samples) {
    s.reason = "too few valid depth samples";
    return s;
  }
  s.overlap = static_cast<double>(s.valid) / s.samples;
  if (s.valid == 0) {
    s.reason = "no projection lands in the reference image";
    return s;
  }
  s.mean_flow = sum / s.valid;
  s.ok = true;
  return s;
}

}  // namespace sure::core
