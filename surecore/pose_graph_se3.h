// SE(3) pose-graph optimisation (scale fixed) on the shared LM engine of the Sim(3) loop-closure graph
// (block_lm.h), for the standard benchmark graphs (g2o files, surecore/io/g2o_io.h). Nodes are world_T_k,
// edges measure i_T_j = T_i^{-1} T_j with a 6×6 information matrix in g2o's order (x, y, z, rx, ry, rz).
// Two objectives:
//
//   chordal  F = Σ κ‖R_j − R_i R_ij‖_F² + τ‖t_j − t_i − R_i t_ij‖²,  τ = 3/tr(Ω_tt⁻¹), κ = 3/(2 tr(Ω_rr⁻¹))
//            (SE-Sync's objective; its minimum is the published optimum, ../shared/data/pgo/README.md)
//   g2o      χ² = Σ eᵀΩe,  e = (t, q.vec) of Z_ij⁻¹ T_i⁻¹ T_j with q.w ≥ 0 (g2o's EdgeSE3; needs Ω ≻ 0)
//
// Update T ← (R Exp(ω), t + R ν) for δ = (ν, ω) (right perturbation); the chordal residual has analytic
// Jacobians and Newton's method (exact Hessian), the g2o error central differences and Gauss–Newton. Start
// from the given nodes or from the chordal initialisation (chordal_init.h).
#pragma once

#include <Eigen/Geometry>
#include <string>
#include <vector>

#include "surecore/block_lm.h"
#include "surecore/lie.h"
#include "surecore/status.h"

namespace sure::core {

struct Se3Edge {
  int i = 0, j = 0;
  Eigen::Isometry3d i_T_j = Eigen::Isometry3d::Identity();
  Matrix6d information = Matrix6d::Identity();  // order (x, y, z, rx, ry, rz)
};

struct Se3Graph {
  std::vector<Eigen::Isometry3d> nodes;  // world_T_k
  std::vector<bool> fixed;               // gauge: empty = node 0 fixed
  std::vector<Se3Edge> edges;
};

enum class Se3Objective { kChordal, kG2o };

// Residual of one edge for the chordal objective: (√κ vec(R_j − R_i R_ij) [9, column-major], √τ (t_j − t_i −
// R_i t_ij) [3]); F = Σ ‖r‖². Optional 12×6 Jacobians with respect to δ_i, δ_j.
using ChordalResidual = Eigen::Matrix<double, 12, 1>;
using ChordalJacobian = Eigen::Matrix<double, 12, 6>;
ChordalResidual ChordalEdgeResidual(const Eigen::Isometry3d& world_T_i, const Eigen::Isometry3d& world_T_j,
                                    const Eigen::Isometry3d& i_T_j, double tau, double kappa,
                                    ChordalJacobian* d_r_d_i = nullptr, ChordalJacobian* d_r_d_j = nullptr);
// The curvature part of the exact Hessian of the chordal terms, Σ_k r_k ∇²r_k, for the residual r above:
// nonzero only in the ω–ω blocks of node i and node j (3×3 each). Newton's method (JᵀJ + S) instead of
// Gauss–Newton (JᵀJ): the benchmark graphs have large residuals at their optimum, where Gauss–Newton
// converges only linearly (iteration counts: docs/results.md).
void ChordalEdgeCurvature(const Eigen::Isometry3d& world_T_i, const Eigen::Isometry3d& world_T_j,
                          const Eigen::Isometry3d& i_T_j, double tau, double kappa, const ChordalResidual& r,
                          Eigen::Matrix3d* S_i, Eigen::Matrix3d* S_j);
// g2o's EdgeSE3 error (translation, quaternion vector part with w ≥ 0).
Vector6d G2oEdgeError(const Eigen::Isometry3d& world_T_i, const Eigen::Isometry3d& world_T_j,
                      const Eigen::Isometry3d& i_T_j);
// The update of the header.
Eigen::Isometry3d Se3Retract(const Eigen::Isometry3d& T, const Vector6d& delta);

// Checks indices, finiteness and the information matrices the objective needs (chordal: both diagonal blocks
// positive definite; g2o: Ω positive semidefinite, see ProjectInformationToPsd). The message names the edge
// by its index.
Status ValidateSe3Graph(const Se3Graph& graph, Se3Objective objective, int* bad_edge = nullptr);
double ObjectiveValue(const Se3Graph& graph, Se3Objective objective);  // F or χ² at the current nodes

// For the g2o objective: every information matrix that is not positive definite is replaced by the nearest
// positive semidefinite matrix in the Frobenius norm (its negative eigenvalues set to 0, Higham 1988): a
// negative eigenvalue would reward error along its direction (χ² unbounded below), a zero one means "no
// information" there, the rest of the edge is kept. Returns the edges found not positive definite (file
// order) with their smallest eigenvalue before the projection.
struct NonPositiveInformation {
  int edge = 0;
  double min_eigenvalue = 0;
};
std::vector<NonPositiveInformation> ProjectInformationToPsd(Se3Graph* graph);

// Replaces the nodes by the chordal initialisation (anchor: the first fixed node, node 0 by default).
Status ChordalInitialization(Se3Graph* graph);

// Optimises the nodes in place; summary costs are F (chordal) or χ² (g2o), not halved.
PgoSummary OptimizeSe3(Se3Graph* graph, Se3Objective objective, const PgoConfig& config);

}  // namespace sure::core
