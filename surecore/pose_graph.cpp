#include "surecore/pose_graph.h"

#include <Eigen/OrderingMethods>
#include <Eigen/SparseCholesky>
#include <Eigen/SparseCore>
#include <algorithm>
#include <array>
#include <cmath>
#include <unordered_map>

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

// Sparse normal equations with a fixed block pattern: H is stored in full (both triangles; the LDLT reads the
// lower one), every 7×7 block's column starts are cached so assembly writes straight into valuePtr().
struct PoseGraph::Solver {
  std::vector<int> var_of_node;  // block column of each node, −1 when fixed
  int num_vars = 0;
  // 64-bit indices and the upper triangle: the type and view SimplicialLDLT factorises in place (with 32-bit
  // indices Eigen takes the reordering path and copies the matrix on every analyse and factorise).
  using SpMat = Eigen::SparseMatrix<double, Eigen::ColMajor, Eigen::Index>;
  SpMat H;
  std::vector<std::array<int, 7>> block_start;  // per block: index in valuePtr() of (row 0, col k)
  struct EdgeBlocks {
    int ii = -1, jj = -1, ij = -1, ji = -1;  // block ids (−1 when a node is fixed)
  };
  std::vector<EdgeBlocks> edge_blocks;
  std::vector<int> diag_index;  // valuePtr() index of each diagonal entry
  Eigen::SimplicialLDLT<SpMat, Eigen::Upper, Eigen::NaturalOrdering<Eigen::Index>> ldlt;
  Eigen::VectorXd g, h_diag;

  void Build(const std::vector<PoseGraphEdge>& edges, const std::vector<bool>& fixed) {
    var_of_node.assign(fixed.size(), -1);
    num_vars = 0;
    for (size_t k = 0; k < fixed.size(); ++k)
      if (!fixed[k]) var_of_node[k] = num_vars++;
    // Fill-reducing ordering on the block graph (AMD over nodes, 49× smaller than over scalars), then the
    // scalar factorisation runs in natural order.
    {
      std::vector<Eigen::Triplet<double>> pattern;
      for (int v = 0; v < num_vars; ++v) pattern.emplace_back(v, v, 1.0);
      for (const PoseGraphEdge& e : edges) {
        const int a = var_of_node[e.i], b = var_of_node[e.j];
        if (a >= 0 && b >= 0 && a != b) pattern.emplace_back(a, b, 1.0), pattern.emplace_back(b, a, 1.0);
      }
      Eigen::SparseMatrix<double> B(num_vars, num_vars);
      B.setFromTriplets(pattern.begin(), pattern.end());
      Eigen::PermutationMatrix<Eigen::Dynamic, Eigen::Dynamic, int> pinv;
      Eigen::AMDOrdering<int>()(B, pinv);
      const Eigen::PermutationMatrix<Eigen::Dynamic, Eigen::Dynamic, int> perm =
          pinv.inverse();  // old -> new
      for (int& v : var_of_node)
        if (v >= 0) v = perm.indices()[v];
    }
    // Block pattern: for each block column, the sorted row blocks (diagonal + both directions of every edge).
    std::vector<std::vector<int>> rows(num_vars);
    for (int v = 0; v < num_vars; ++v) rows[v].push_back(v);
    for (const PoseGraphEdge& e : edges) {
      const int a = var_of_node[e.i], b = var_of_node[e.j];
      if (a >= 0 && b >= 0 && a != b) rows[a].push_back(b), rows[b].push_back(a);
    }
    std::vector<int> first_block(num_vars + 1, 0);
    for (int v = 0; v < num_vars; ++v) {
      std::sort(rows[v].begin(), rows[v].end());
      rows[v].erase(std::unique(rows[v].begin(), rows[v].end()), rows[v].end());
      first_block[v + 1] = first_block[v] + static_cast<int>(rows[v].size());
    }
    auto block = [&](int rb, int cb) {
      return first_block[cb] +
             static_cast<int>(std::lower_bound(rows[cb].begin(), rows[cb].end(), rb) - rows[cb].begin());
    };
    edge_blocks.assign(edges.size(), {});
    for (size_t e = 0; e < edges.size(); ++e) {
      const int a = var_of_node[edges[e].i], b = var_of_node[edges[e].j];
      EdgeBlocks& eb = edge_blocks[e];
      if (a >= 0) eb.ii = block(a, a);
      if (b >= 0) eb.jj = block(b, b);
      if (a >= 0 && b >= 0 && a != b) {
        eb.ij = block(a, b);
        eb.ji = block(b, a);
      }
    }
    // Scalar compressed-column pattern written directly: column 7·cb + c holds rows 7·rb … 7·rb + 6 per
    // block.
    const int n = 7 * num_vars;
    H.resize(n, n);
    H.makeCompressed();
    H.resizeNonZeros(49 * first_block[num_vars]);
    Eigen::Index* outer = H.outerIndexPtr();
    Eigen::Index* inner = H.innerIndexPtr();
    block_start.assign(first_block[num_vars], {});
    int pos = 0;
    for (int cb = 0; cb < num_vars; ++cb)
      for (int c = 0; c < 7; ++c) {
        outer[7 * cb + c] = pos;
        for (size_t p = 0; p < rows[cb].size(); ++p) {
          block_start[first_block[cb] + p][c] = pos;
          for (int r = 0; r < 7; ++r) inner[pos++] = 7 * rows[cb][p] + r;
        }
      }
    outer[n] = pos;
    diag_index.resize(7 * num_vars);
    for (int v = 0; v < num_vars; ++v)
      for (int c = 0; c < 7; ++c) diag_index[7 * v + c] = block_start[block(v, v)][c] + c;
    ldlt.analyzePattern(H);
    g.resize(7 * num_vars);
    h_diag.resize(7 * num_vars);
  }

  void AddBlock(int blk, const Matrix7d& m) {
    if (blk < 0) return;
    double* val = H.valuePtr();
    for (int c = 0; c < 7; ++c)
      for (int r = 0; r < 7; ++r) val[block_start[blk][c] + r] += m(r, c);
  }

  // Fills H and g at the given node values; returns the cost.
  double Linearize(const std::vector<Sim3>& nodes, const std::vector<PoseGraphEdge>& edges) {
    std::fill(H.valuePtr(), H.valuePtr() + H.nonZeros(), 0.0);
    g.setZero();
    double cost = 0.0;
    for (size_t e = 0; e < edges.size(); ++e) {
      const PoseGraphEdge& ed = edges[e];
      Matrix7d Ji, Jj;
      const Vector7d r = EdgeResidual(nodes[ed.i], nodes[ed.j], ed.i_T_j, &Ji, &Jj);
      cost += 0.5 * r.dot(ed.information * r);
      const int a = var_of_node[ed.i], b = var_of_node[ed.j];
      const EdgeBlocks& eb = edge_blocks[e];
      const Matrix7d JiT_O = Ji.transpose() * ed.information, JjT_O = Jj.transpose() * ed.information;
      if (a >= 0) {
        AddBlock(eb.ii, JiT_O * Ji);
        g.segment<7>(7 * a) += JiT_O * r;
      }
      if (b >= 0) {
        AddBlock(eb.jj, JjT_O * Jj);
        g.segment<7>(7 * b) += JjT_O * r;
      }
      if (eb.ij >= 0) {
        const Matrix7d Hij = JiT_O * Jj;
        AddBlock(eb.ij, Hij);
        AddBlock(eb.ji, Hij.transpose());
      }
    }
    for (int k = 0; k < 7 * num_vars; ++k) h_diag[k] = H.valuePtr()[diag_index[k]];
    return cost;
  }

  void SetDamping(double lambda) {
    for (int k = 0; k < 7 * num_vars; ++k)
      H.valuePtr()[diag_index[k]] = h_diag[k] + lambda * std::max(h_diag[k], 1e-9);
  }
};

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

namespace {

Sim3 retract(const Sim3& T, const Vector7d& d) {
  Sim3 out = T * sim3_exp(d);
  out.R = Eigen::Quaterniond(out.R).normalized().toRotationMatrix();
  return out;
}

}  // namespace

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
    solver_ = std::make_shared<Solver>();
    solver_->Build(edges_, fixed_);
    structure_changed_ = false;
  }
  Solver& S = *solver_;
  double cost = S.Linearize(nodes_, edges_);
  sum.initial_cost = sum.final_cost = cost;
  if (cost <= 1e-30) {
    sum.status = PgoStatus::kConverged;
    sum.message = "already consistent (zero cost)";
    return sum;
  }
  double lambda = cfg.lambda_init;
  std::vector<Sim3> candidate(nodes_.size());
  sum.status = PgoStatus::kMaxIterations;
  sum.message = "reached max_iterations";
  while (sum.iterations < cfg.max_iterations) {
    ++sum.iterations;
    S.SetDamping(lambda);
    S.ldlt.factorize(S.H);
    Eigen::VectorXd delta;
    bool solved = S.ldlt.info() == Eigen::Success;
    if (solved) {
      delta = S.ldlt.solve(-S.g);
      solved = delta.allFinite();
    }
    if (solved) {
      for (int k = 0; k < num_nodes(); ++k) {
        const int v = S.var_of_node[k];
        candidate[k] = v < 0 ? nodes_[k] : retract(nodes_[k], delta.segment<7>(7 * v));
      }
      double new_cost = 0.0;
      for (const PoseGraphEdge& e : edges_) {
        const Vector7d r = EdgeResidual(candidate[e.i], candidate[e.j], e.i_T_j);
        new_cost += 0.5 * r.dot(e.information * r);
      }
      const double max_step = delta.lpNorm<Eigen::Infinity>();
      if (std::isfinite(new_cost) && new_cost < cost) {
        nodes_.swap(candidate);
        const double rel = (cost - new_cost) / cost;
        cost = new_cost;
        ++sum.accepted_steps;
        lambda = std::max(lambda * cfg.lambda_down, 1e-15);
        if (rel < cfg.function_tolerance || max_step < cfg.step_tolerance || cost <= 1e-30) {
          sum.status = PgoStatus::kConverged;
          sum.message = strformat("converged: relative cost decrease %.3g, max step %.3g", rel, max_step);
          break;
        }
        S.Linearize(nodes_, edges_);
        continue;
      }
      if (max_step < cfg.step_tolerance) {
        sum.status = PgoStatus::kConverged;
        sum.message = strformat("converged: no decrease at step %.3g", max_step);
        break;
      }
    }
    lambda *= cfg.lambda_up;
    if (lambda > cfg.lambda_max) {
      sum.status = solved ? PgoStatus::kConverged : PgoStatus::kSolverFailed;
      sum.message = solved ? "converged: no further decrease (lambda at its maximum)"
                           : "sparse LDLT failed and lambda reached its maximum; best poses kept";
      break;
    }
  }
  sum.final_cost = cost;
  return sum;
}

}  // namespace sure::core
