#include "apps/suremap/ate.h"

#include <Eigen/SVD>
#include <algorithm>
#include <cmath>

namespace sure::app {

AteResult AteRmse(const std::vector<Eigen::Vector3d>& est, const std::vector<Eigen::Vector3d>& gt,
                  bool sim3) {
  AteResult r;
  const size_t n = std::min(est.size(), gt.size());
  if (n < 3) return r;
  Eigen::Vector3d mx = Eigen::Vector3d::Zero(), my = Eigen::Vector3d::Zero();
  for (size_t i = 0; i < n; ++i) mx += est[i], my += gt[i];
  mx /= n;
  my /= n;
  double sx = 0;
  Eigen::Matrix3d Sxy = Eigen::Matrix3d::Zero();
  for (size_t i = 0; i < n; ++i) {
    sx += (est[i] - mx).squaredNorm();
    Sxy += (gt[i] - my) * (est[i] - mx).transpose();
  }
  sx /= n;
  Sxy /= n;
  if (!(sx > 0)) return r;
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(Sxy, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d S = Eigen::Matrix3d::Identity();
  if (svd.matrixU().determinant() * svd.matrixV().determinant() < 0) S(2, 2) = -1;
  const Eigen::Matrix3d R = svd.matrixU() * S * svd.matrixV().transpose();
  const double c = sim3 ? (svd.singularValues().asDiagonal() * S).trace() / sx : 1.0;
  const Eigen::Vector3d t = my - c * R * mx;
  double sum = 0;
  for (size_t i = 0; i < n; ++i) sum += (c * R * est[i] + t - gt[i]).squaredNorm();
  r.rmse = std::sqrt(sum / n);
  r.scale = c;
  r.pairs = static_cast<int>(n);
  r.ok = std::isfinite(r.rmse);
  return r;
}

AteResult AteRmseStamped(const std::vector<double>& es, const std::vector<Eigen::Isometry3d>& est,
                         const std::vector<double>& gs, const std::vector<Eigen::Isometry3d>& gt, bool sim3,
                         double first_stamp, double max_dt) {
  std::vector<Eigen::Vector3d> a, b;
  // For each estimated stamp the nearest ground-truth stamp (gs need not be sorted).
  std::vector<size_t> order(gs.size());
  for (size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::sort(order.begin(), order.end(), [&](size_t x, size_t y) { return gs[x] < gs[y]; });
  for (size_t i = 0; i < est.size() && i < es.size(); ++i) {
    if (es[i] < first_stamp) continue;
    auto it =
        std::lower_bound(order.begin(), order.end(), es[i], [&](size_t k, double s) { return gs[k] < s; });
    double best = max_dt + 1;
    size_t bk = 0;
    for (auto jt : {it, it == order.begin() ? it : it - 1})
      if (jt != order.end() && std::abs(gs[*jt] - es[i]) < best) best = std::abs(gs[*jt] - es[i]), bk = *jt;
    if (best > max_dt) continue;
    a.push_back(est[i].translation());
    b.push_back(gt[bk].translation());
  }
  return AteRmse(a, b, sim3);
}

}  // namespace sure::app
