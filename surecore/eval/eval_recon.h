// Dense-reconstruction metrics (§7, the LingBot-Map / SURE-Map protocol):
//   1. Sim(3) Umeyama on per-pixel correspondences (predicted vs ground-truth points of pixels valid in
//   both);
//   2. voxel down-sampling of both clouds (Open3D semantics: cells of `voxel` from min − voxel/2, points
//   averaged);
//   3. point-to-point ICP of the prediction onto the ground truth (identity start, max correspondence
//   distance,
//      ≤ iterations, stop when fitness and inlier RMSE change by less than the relative tolerance);
//   4. nearest-neighbour distances d: Acc = mean_p d(p, GT), Comp = mean_g d(g, P), Chamfer = (Acc + Comp) /
//   2,
//      precision / recall = % of distances < τ, F1 = harmonic mean.
#pragma once

#include <Eigen/Geometry>
#include <vector>

#include "surecore/eval/eval_ate.h"
#include "surecore/status.h"

namespace sure::core {

struct ReconEvalConfig {
  double voxel = 0.0078125;        // down-sampling cell [m]
  double icp_max_distance = 0.1;   // [m]
  int icp_iterations = 20;         //
  double icp_relative_tol = 1e-6;  // on fitness and inlier RMSE
  double threshold = 0.05;         // τ [m]
  bool icp = true;                 // step 3 on/off
};

struct ReconMetrics {
  double acc = 0, comp = 0, chamfer = 0, precision = 0, recall = 0, f1 = 0;  // precision/recall/F1 in %
  int pred_points = 0, gt_points = 0;                                        // after down-sampling
  Eigen::Isometry3d icp_gt_T_pred = Eigen::Isometry3d::Identity();
  int icp_iterations = 0;
};

// Step 1: the similarity mapping predicted points onto ground-truth ones (paired, same length).
Status AlignPixelCorrespondences(const std::vector<Eigen::Vector3d>& pred,
                                 const std::vector<Eigen::Vector3d>& gt, UmeyamaResult* gt_S_pred);
std::vector<Eigen::Vector3d> VoxelDownsample(const std::vector<Eigen::Vector3d>& points, double voxel);
// Steps 2–4 on clouds already in the same frame (after step 1 when correspondences exist).
Status EvaluateReconstruction(const std::vector<Eigen::Vector3d>& pred,
                              const std::vector<Eigen::Vector3d>& gt, const ReconEvalConfig& config,
                              ReconMetrics* out);

}  // namespace sure::core
