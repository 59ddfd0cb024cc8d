// Sim(3) pose-graph optimisation (§6): nodes are camera-to-world similarities world_T_i, edges measure the
// relative motion i_T_j = T_i^{-1} T_j with a 7×7 information matrix (tangent order ν, ω, σ of
// surecore/lie.h).
//
//   residual  r_ij = log(Z_ij^{-1} T_i^{-1} T_j) ∈ sim(3),      cost = ½ Σ r_ij^T Ω_ij r_ij
//   update    T_k ← T_k exp(δ_k)  (right perturbation, camera frame)
//   Jacobians ∂r/∂δ_j = J_r^{-1}(r),  ∂r/∂δ_i = −J_r^{-1}(r) Ad(T_j^{-1} T_i)
//
// Levenberg–Marquardt with Marquardt scaling (H + λ diag H) and Eigen's SimplicialLDLT on the sparse normal
// equations (block_lm.h, shared with the SE(3) graphs of pose_graph_se3.h); the symbolic analysis is done
// once per graph structure. Fixed nodes (node 0 by default: the gauge) are left out of the unknowns. The
// graph keeps its node values, so calling Optimize() again after adding nodes and a loop edge warm-starts
// from the previous solution (online use).
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "surecore/block_lm.h"
#include "surecore/config.h"
#include "surecore/lie.h"
#include "surecore/status.h"

namespace sure::core {

struct PoseGraphEdge {
  int i = 0, j = 0;                             // from node i to node j
  Sim3 i_T_j;                                   // measured T_i^{-1} T_j
  Matrix7d information = Matrix7d::Identity();  // Ω
};

// Residual of one edge with optional analytic Jacobians (7×7 each) with respect to right perturbations of
// T_i, T_j.
Vector7d EdgeResidual(const Sim3& world_T_i, const Sim3& world_T_j, const Sim3& i_T_j,
                      Matrix7d* d_r_d_i = nullptr, Matrix7d* d_r_d_j = nullptr);

// Information matrix w · I.
Matrix7d IsotropicInformation(double w);

class PoseGraph {
 public:
  // Adds a node and returns its id (0, 1, …). Node 0 is fixed (gauge) unless SetFixed(0, false) is called.
  int AddNode(const Sim3& world_T_node);
  const Sim3& node(int id) const { return nodes_[id]; }
  const std::vector<Sim3>& nodes() const { return nodes_; }
  int num_nodes() const { return static_cast<int>(nodes_.size()); }
  void SetNode(int id, const Sim3& world_T_node) { nodes_[id] = world_T_node; }  // e.g. a chordal start
  void SetFixed(int id, bool fixed);
  bool fixed(int id) const { return fixed_[id]; }

  // Adds an edge; the measurement is validated in Optimize().
  void AddEdge(const PoseGraphEdge& edge);
  // Sequential edge from the current node values (the odometry measured by the chain).
  void AddEdgeFromCurrent(int i, int j, const Matrix7d& information);
  const std::vector<PoseGraphEdge>& edges() const { return edges_; }

  double Cost() const;  // ½ Σ rᵀΩr at the current node values
  PgoSummary Optimize(const PgoConfig& config);

 private:
  std::vector<Sim3> nodes_;
  std::vector<bool> fixed_;
  std::vector<PoseGraphEdge> edges_;
  bool structure_changed_ = true;                 // re-run the symbolic analysis on the next Optimize()
  std::shared_ptr<BlockSparseSystem<7>> solver_;  // cached sparse structure and factorisation
};

}  // namespace sure::core
