// Chordal initialisation of a pose graph (Carlone, Tron, Daniilidis, Dellaert, ICRA 2015, "Initialization
// techniques for 3D SLAM"): three linear least-squares problems on the graph, each a sparse Cholesky solve
// with the anchor node held at its pose.
//
//   rotations     min Σ κ_ij ‖R_j − R_i R_ij‖_F²  over unconstrained 3×3 matrices (row by row: three
//   right-hand
//                 sides of one system), then each R_k projected to SO(3) (nearest rotation, SVD)
//   scales        min Σ w_ij (log s_j − log s_i − log s_ij)²          (Sim(3) graphs only; else s = 1)
//   translations  min Σ τ_ij ‖t_j − t_i − s_i R_i t_ij‖²              (R, s from the steps above)
//
// The anchor keeps its given pose; the graph must be connected.
#pragma once

#include <vector>

#include "surecore/lie.h"
#include "surecore/pose_graph.h"
#include "surecore/status.h"

namespace sure::core {

struct RelativeMotion {
  int i = 0, j = 0;  // measured i_T_j = T_i^{-1} T_j
  Sim3 i_T_j;
  double kappa = 1.0;    // rotation weight (chordal)
  double tau = 1.0;      // translation weight
  double w_scale = 1.0;  // log-scale weight (estimate_scale only)
};

// `poses` holds num_nodes poses on entry (only poses[anchor] is read) and the initialisation on return.
Status ChordalInitialization(const std::vector<RelativeMotion>& edges, int anchor, bool estimate_scale,
                             std::vector<Sim3>* poses);

// The Sim(3) loop-closure graph (pose_graph.h) initialised in place: κ, τ from its information blocks as
// below, the log-scale weight Ω_σσ; anchor = the first fixed node (its pose kept). With estimate_scale =
// false every scale is set to 1.
Status ChordalInitialization(PoseGraph* graph, bool estimate_scale = true);

// Weights of an information matrix with the translation block first: τ = 3 / tr(Ω_tt⁻¹),
// κ = 3 / (2 tr(Ω_rr⁻¹)) (SE-Sync's isotropic approximation); false unless both blocks are positive definite.
bool IsotropicWeights(const Eigen::Matrix3d& info_tt, const Eigen::Matrix3d& info_rr, double* tau,
                      double* kappa);

}  // namespace sure::core
