#include "surecore/pose_graph.h"

#include <algorithm>
#include <cmath>

namespace sure::core {

Vector7d EdgeResidual(const Sim3& world_T_i, const Sim3& world_T_j, const Sim3& i_T_j, Matrix7d* d_r_d_i,
                      Matrix7d* d_r_d_j) {
  const Sim3 i_T_j_est = world_T_i.inverse() * world_T_j;
  const Vector7d r = sim3_log(i_T_j.inverse() * i_T_j_est);
  if (d_r_d_i || d_r_d_j) {
    const Matrix7d Jr_inv = sim3_right_jacobian_inverse(r);
    if (d_r_d_j) *d_r_d_j = Jr_inv;
    if (d_r_d_i) *d_r_d_i = -Jr_inv * sim3_adjoint(i_T_j_est.inverse());
  }
  return r;
}

Matrix7d IsotropicInformation(double w) {
  return w * Matrix7d::Identity();
}

const char* ToString(PgoStatus status) {
  switch (status) {
    case PgoStatus::kConverged:
      return "converged";
    case PgoStatus::kMaxIterations:
      return "max_iterations";
    case PgoStatus::kNoFreeNodes:
      return "no_free_nodes";
    case PgoStatus::kBadInput:
      return "bad_input";
    case PgoStatus::kSolverFailed:
      return "solver_failed";
  }
  return "unknown";
}

namespace {

// The Sim(3) graph as a problem of the shared LM engine (block_lm.h).
struct Sim3Problem {
  using State = Sim3;
  const std::vector<PoseGraphEdge>& edges;

  double Linearize(const std::vector<Sim3>& nodes, BlockSparseSystem<7>& sys) const {
    sys.SetZero();
    double cost = 0.0;
    for (size_t e = 0; e < edges.size(); ++e) {
      const PoseGraphEdge& ed = edges[e];
      Matrix7d Ji, Jj;
      const Vector7d r = EdgeResidual(nodes[ed.i], nodes[ed.j], ed.i_T_j, &Ji, &Jj);
      cost += 0.5 * r.dot(ed.information * r);
      const Matrix7d JiT_O = Ji.transpose() * ed.information, JjT_O = Jj.transpose() * ed.information;
      sys.AddPair(e, JiT_O * Ji, JiT_O * Jj, JjT_O * Jj, JiT_O * r, JjT_O * r);
    }
    return cost;
  }
  double Cost(const std::vector<Sim3>& nodes) const {
    double cost = 0.0;
    for (const PoseGraphEdge& e : edges) {
      const Vector7d r = EdgeResidual(nodes[e.i], nodes[e.j], e.i_T_j);
      cost += 0.5 * r.dot(e.information * r);
    }
    return cost;
  }
  Sim3 Retract(const Sim3& T, const Vector7d& d) const {
    Sim3 out = T * sim3_exp(d);
    out.R = Eigen::Quaterniond(out.R).normalized().toRotationMatrix();
    return out;
  }
};

}  // namespace

int PoseGraph::AddNode(const Sim3& world_T_node) {
  nodes_.push_back(world_T_node);
  fixed_.push_back(nodes_.size() == 1);
  structure_changed_ = true;
  return num_nodes() - 1;
}

void PoseGraph::SetFixed(int id, bool fixed) {
  fixed_[id] = fixed;
  structure_changed_ = true;
}

void PoseGraph::AddEdge(const PoseGraphEdge& edge) {
  edges_.push_back(edge);
  structure_changed_ = true;
}

void PoseGraph::AddEdgeFromCurrent(int i, int j, const Matrix7d& information) {
  AddEdge({i, j, nodes_[i].inverse() * nodes_[j], information});
}

double PoseGraph::Cost() const {
  double cost = 0.0;
  for (const PoseGraphEdge& e : edges_) {
    const Vector7d r = EdgeResidual(nodes_[e.i], nodes_[e.j], e.i_T_j);
    cost += 0.5 * r.dot(e.information * r);
  }
  return cost;
}

PgoSummary PoseGraph::Optimize(const PgoConfig& cfg) {
  PgoSummary sum;
  for (size_t e = 0; e < edges_.size(); ++e) {
    const PoseGraphEdge& ed = edges_[e];
    if (ed.i < 0 || ed.j < 0 || ed.i >= num_nodes() || ed.j >= num_nodes() || ed.i == ed.j) {
      sum.message = strformat("edge %zu joins nodes %d and %d; expected two distinct ids in [0, %d)", e, ed.i,
                              ed.j, num_nodes());
      return sum;
    }
    if (!ed.i_T_j.IsValid() || !ed.information.allFinite()) {
      sum.message =
          strformat("edge %zu (%d -> %d) has a non-finite measurement or information", e, ed.i, ed.j);
      return sum;
    }
  }
  for (int k = 0; k < num_nodes(); ++k)
    if (!nodes_[k].IsValid()) {
      sum.message = strformat("node %d has a non-finite pose or a non-positive scale", k);
      return sum;
    }
  const bool any_free = std::find(fixed_.begin(), fixed_.end(), false) != fixed_.end();
  if (edges_.empty() || !any_free) {
    sum.status = PgoStatus::kNoFreeNodes;
    sum.initial_cost = sum.final_cost = Cost();
    sum.message = edges_.empty() ? "no edges: poses unchanged" : "every node is fixed: poses unchanged";
    return sum;
  }
  if (!solver_ || structure_changed_) {
    std::vector<std::pair<int, int>> pairs;
    pairs.reserve(edges_.size());
    for (const PoseGraphEdge& e : edges_) pairs.emplace_back(e.i, e.j);
    solver_ = std::make_shared<BlockSparseSystem<7>>();
    solver_->Build(pairs, fixed_);
    structure_changed_ = false;
  }
  Sim3Problem problem{edges_};
  return MinimizeLevenbergMarquardt(problem, *solver_, nodes_, cfg);
}

}  // namespace sure::core
