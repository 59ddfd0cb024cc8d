// Test helper: exact z-depth of a camera inside an axis-aligned box room (convex, so no occlusion), plus
// small pose helpers. Gives depth maps with planar patches facing all three axes, so translation is fully
// observable.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cmath>
#include <limits>
#include <vector>

#include "surecore/camera.h"

namespace sure::test {

struct Room {
  Eigen::Vector3d lo{-2.0, -1.5, -1.0}, hi{2.0, 1.5, 4.0};

  // z-depth of the ray through (u, v) of a camera world_T_cam; NaN when the camera is outside.
  double RayDepth(const Eigen::Isometry3d& world_T_cam, const sure::core::Pinhole& K, double u,
                  double v) const {
    const Eigen::Vector3d d = world_T_cam.linear() * K.Unproject(u, v, 1.0);  // z_cam = 1 along the ray
    const Eigen::Vector3d o = world_T_cam.translation();
    double best = std::numeric_limits<double>::infinity();
    for (int k = 0; k < 3; ++k) {
      if (std::abs(d[k]) < 1e-12) continue;
      const double lam = ((d[k] > 0 ? hi[k] : lo[k]) - o[k]) / d[k];
      if (lam > 0 && lam < best) best = lam;
    }
    return std::isfinite(best) ? best : std::numeric_limits<double>::quiet_NaN();
  }

  std::vector<float> Render(const Eigen::Isometry3d& world_T_cam, const sure::core::Pinhole& K, int w,
                            int h) const {
    std::vector<float> out(static_cast<size_t>(w) * h);
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x)
        out[static_cast<size_t>(y) * w + x] = static_cast<float>(RayDepth(world_T_cam, K, x, y));
    return out;
  }
};

inline Eigen::Isometry3d MakePose(const Eigen::Vector3d& axis_angle, const Eigen::Vector3d& t) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  const double a = axis_angle.norm();
  if (a > 0) T.linear() = Eigen::AngleAxisd(a, axis_angle / a).toRotationMatrix();
  T.translation() = t;
  return T;
}

inline sure::core::DepthMap View(const std::vector<float>& d, int w, int h) {
  return {d.data(), w, h, w};
}

}  // namespace sure::test
