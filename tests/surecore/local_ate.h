// Test helper: Sim(3)-aligned ATE-RMSE on positions (Umeyama as in evo, sure-map-method.md §7), local to the
// self-correction tests so they do not wait for the evaluation module.
#pragma once

#include <Eigen/Dense>
#include <Eigen/Geometry>
#include <cmath>
#include <vector>

namespace sure::test {

// RMSE of c R x + t − y after the Sim(3) Umeyama fit of est (x) onto ref (y); frames [first, n).
inline double AteSim3(const std::vector<Eigen::Isometry3d>& est, const std::vector<Eigen::Isometry3d>& ref,
                      int first = 0) {
  const int n = static_cast<int>(std::min(est.size(), ref.size())) - first;
  if (n < 3) return NAN;
  Eigen::Matrix3Xd X(3, n), Y(3, n);
  for (int i = 0; i < n; ++i) {
    X.col(i) = est[first + i].translation();
    Y.col(i) = ref[first + i].translation();
  }
  const Eigen::Vector3d mx = X.rowwise().mean(), my = Y.rowwise().mean();
  const Eigen::Matrix3Xd Xc = X.colwise() - mx, Yc = Y.colwise() - my;
  const double sx = Xc.colwise().squaredNorm().mean();
  const Eigen::Matrix3d Sxy = Yc * Xc.transpose() / n;
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(Sxy, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d S = Eigen::Matrix3d::Identity();
  if (svd.matrixU().determinant() * svd.matrixV().determinant() < 0) S(2, 2) = -1;
  const Eigen::Matrix3d R = svd.matrixU() * S * svd.matrixV().transpose();
  const double c = (svd.singularValues().asDiagonal() * S).trace() / sx;
  const Eigen::Vector3d t = my - c * R * mx;
  return std::sqrt(((c * R * X).colwise() + t - Y).colwise().squaredNorm().mean());
}

}  // namespace sure::test
