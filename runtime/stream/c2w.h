// The [3, 4] row-major camera-to-world matrices of FrameOutput (c2w, world_c2w) as Eigen isometries and back.
#pragma once

#include <Eigen/Geometry>
#include <array>

namespace sure {

template <class Real>
Eigen::Isometry3d c2w_isometry(const std::array<Real, 12>& c2w) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) T.linear()(r, c) = c2w[4 * r + c];
    T.translation()[r] = c2w[4 * r + 3];
  }
  return T;
}

inline std::array<double, 12> isometry_c2w(const Eigen::Isometry3d& T) {
  std::array<double, 12> p{};
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) p[4 * r + c] = T.linear()(r, c);
    p[4 * r + 3] = T.translation()[r];
  }
  return p;
}

}  // namespace sure
