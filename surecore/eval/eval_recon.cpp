#include "surecore/eval/eval_recon.h"

#include <Eigen/SVD>
#include <cmath>
#include <map>
#include <tuple>

#include "surecore/kdtree.h"

namespace sure::core {

Status AlignPixelCorrespondences(const std::vector<Eigen::Vector3d>& pred,
                                 const std::vector<Eigen::Vector3d>& gt, UmeyamaResult* out) {
  if (pred.size() != gt.size())
    return Status::Error(strformat("pixel correspondences: %zu predicted against %zu ground-truth points",
                                   pred.size(), gt.size()));
  Eigen::Matrix3Xd x(3, pred.size()), y(3, gt.size());
  for (size_t k = 0; k < pred.size(); ++k) x.col(k) = pred[k], y.col(k) = gt[k];
  return UmeyamaAlignment(x, y, true, out);
}

std::vector<Eigen::Vector3d> VoxelDownsample(const std::vector<Eigen::Vector3d>& pts, double voxel) {
  if (pts.empty() || !(voxel > 0)) return pts;
  Eigen::Vector3d lo = pts[0];
  for (const auto& p : pts) lo = lo.cwiseMin(p);
  lo.array() -= 0.5 * voxel;
  std::map<std::tuple<long, long, long>, std::pair<Eigen::Vector3d, int>> cells;
  for (const auto& p : pts) {
    const Eigen::Vector3d c = (p - lo) / voxel;
    auto& cell = cells[{long(std::floor(c.x())), long(std::floor(c.y())), long(std::floor(c.z()))}];
    if (cell.second == 0) cell.first.setZero();
    cell.first += p;
    ++cell.second;
  }
  std::vector<Eigen::Vector3d> out;
  out.reserve(cells.size());
  for (const auto& [key, cell] : cells) out.push_back(cell.first / cell.second);
  return out;
}

namespace {

// Point-to-point ICP (Open3D's registration_icp with TransformationEstimationPointToPoint).
Eigen::Isometry3d icp_point_to_point(const std::vector<Eigen::Vector3d>& src, const KdTree3& tgt_tree,
                                     const std::vector<Eigen::Vector3d>& tgt, const ReconEvalConfig& cfg,
                                     int* iterations) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  const double max_d2 = cfg.icp_max_distance * cfg.icp_max_distance;
  double prev_fitness = 0, prev_rmse = 0;
  *iterations = 0;
  for (int it = 0; it <= cfg.icp_iterations; ++it) {
    std::vector<Eigen::Vector3d> xs, ys;
    double sq = 0;
    for (const auto& p : src) {
      const Eigen::Vector3d q = T * p;
      double d2;
      const int j = tgt_tree.Nearest(q, &d2, max_d2);
      if (j < 0) continue;
      xs.push_back(q);
      ys.push_back(tgt[j]);
      sq += d2;
    }
    const double fitness = src.empty() ? 0 : double(xs.size()) / src.size();
    const double rmse = xs.empty() ? 0 : std::sqrt(sq / xs.size());
    if (it > 0 && std::abs(prev_fitness - fitness) < cfg.icp_relative_tol &&
        std::abs(prev_rmse - rmse) < cfg.icp_relative_tol)
      break;
    if (it == cfg.icp_iterations || xs.size() < 3) break;
    prev_fitness = fitness;
    prev_rmse = rmse;
    Eigen::Matrix3Xd X(3, xs.size()), Y(3, ys.size());
    for (size_t k = 0; k < xs.size(); ++k) X.col(k) = xs[k], Y.col(k) = ys[k];
    UmeyamaResult u;
    if (!UmeyamaAlignment(X, Y, false, &u).ok()) break;
    Eigen::Isometry3d step = Eigen::Isometry3d::Identity();
    step.linear() = u.R;
    step.translation() = u.t;
    T = step * T;
    ++*iterations;
  }
  return T;
}

}  // namespace

Status EvaluateReconstruction(const std::vector<Eigen::Vector3d>& pred_in,
                              const std::vector<Eigen::Vector3d>& gt_in, const ReconEvalConfig& cfg,
                              ReconMetrics* out) {
  if (pred_in.empty() || gt_in.empty())
    return Status::Error(
        strformat("reconstruction metrics need points in both clouds (%zu predicted, %zu GT)", pred_in.size(),
                  gt_in.size()));
  for (const auto* c : {&pred_in, &gt_in})
    for (const auto& p : *c)
      if (!p.allFinite()) return Status::Error("reconstruction metrics: non-finite point (NaN or inf)");
  std::vector<Eigen::Vector3d> pred = VoxelDownsample(pred_in, cfg.voxel),
                               gt = VoxelDownsample(gt_in, cfg.voxel);
  const KdTree3 gt_tree(gt);
  ReconMetrics m;
  if (cfg.icp) {
    m.icp_gt_T_pred = icp_point_to_point(pred, gt_tree, gt, cfg, &m.icp_iterations);
    for (auto& p : pred) p = m.icp_gt_T_pred * p;
  }
  const KdTree3 pred_tree(pred);
  double acc = 0, comp = 0;
  int prec_n = 0, rec_n = 0;
  for (const auto& p : pred) {
    double d2;
    gt_tree.Nearest(p, &d2);
    const double d = std::sqrt(d2);
    acc += d;
    prec_n += d < cfg.threshold;
  }
  for (const auto& g : gt) {
    double d2;
    pred_tree.Nearest(g, &d2);
    const double d = std::sqrt(d2);
    comp += d;
    rec_n += d < cfg.threshold;
  }
  m.pred_points = int(pred.size());
  m.gt_points = int(gt.size());
  m.acc = acc / pred.size();
  m.comp = comp / gt.size();
  m.chamfer = 0.5 * (m.acc + m.comp);
  m.precision = 100.0 * prec_n / pred.size();
  m.recall = 100.0 * rec_n / gt.size();
  m.f1 = m.precision + m.recall > 0 ? 2 * m.precision * m.recall / (m.precision + m.recall) : 0.0;
  *out = m;
  return Status::Ok();
}

}  // namespace sure::core
