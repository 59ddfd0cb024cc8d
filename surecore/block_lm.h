// The one Levenberg–Marquardt engine of surecore's pose graphs: sparse normal equations over D×D blocks
// (one block column per free node) and the damped iteration, shared by the Sim(3) loop-closure graph
// (pose_graph.h, D = 7), the SE(3) benchmark graphs (pose_graph_se3.h, D = 6) and the linear chordal
// initialisation (chordal_init.h, D = 3 and 1).
//
//   H = Σ_e J_eᵀ Ω_e J_e,  g = Σ_e J_eᵀ Ω_e r_e;   step (H + λ diag H) δ = −g   (Marquardt scaling)
//
// The fill-reducing ordering is AMD on the block graph (D² times smaller than over scalars); H's lower
// triangle is stored in the block pattern of its Cholesky factor (symbolic factorisation once per graph
// structure), and the numeric factorisation L Lᵀ works on fixed-size D×D blocks (right-looking: each column
// updates the trailing ones), several times faster than a scalar sparse LDLᵀ on the same pattern.
#pragma once

#include <Eigen/Cholesky>
#include <Eigen/OrderingMethods>
#include <Eigen/SparseCore>
#include <Eigen/StdVector>
#include <algorithm>
#include <array>
#include <cmath>
#include <utility>
#include <vector>

#include "surecore/config.h"
#include "surecore/status.h"

namespace sure::core {

enum class PgoStatus {
  kConverged,      // relative cost decrease or step below tolerance (or the cost is already zero)
  kMaxIterations,  // stopped at max_iterations; the result is the best found
  kNoFreeNodes,    // nothing to optimise (all nodes fixed or no edges); poses unchanged
  kBadInput,       // edge index out of range, non-finite measurement or pose; poses unchanged
  kSolverFailed,   // the factorisation failed and λ grew past lambda_max; best poses kept
};

struct PgoSummary {
  PgoStatus status = PgoStatus::kBadInput;
  int iterations = 0;         // LM iterations run (accepted + rejected)
  int accepted_steps = 0;     //
  double initial_cost = 0.0;  // the problem's cost before (pose_graph.h: ½ Σ rᵀΩr)
  double final_cost = 0.0;    // ... and after
  std::string message;        // why it stopped, in words
  bool ok() const { return status == PgoStatus::kConverged || status == PgoStatus::kMaxIterations; }
};

const char* ToString(PgoStatus status);

template <int D>
class BlockSparseSystem {
 public:
  using Block = Eigen::Matrix<double, D, D>;
  using Vec = Eigen::Matrix<double, D, 1>;

  // Pattern of the graph: `fixed[k]` nodes are left out of the unknowns; pairs are (i, j) node ids.
  void Build(const std::vector<std::pair<int, int>>& pairs, const std::vector<bool>& fixed) {
    var_of_node_.assign(fixed.size(), -1);
    num_vars_ = 0;
    for (size_t k = 0; k < fixed.size(); ++k)
      if (!fixed[k]) var_of_node_[k] = num_vars_++;
    {
      std::vector<Eigen::Triplet<double>> pattern;
      for (int v = 0; v < num_vars_; ++v) pattern.emplace_back(v, v, 1.0);
      for (const auto& [i, j] : pairs) {
        const int a = var_of_node_[i], b = var_of_node_[j];
        if (a >= 0 && b >= 0 && a != b) pattern.emplace_back(a, b, 1.0), pattern.emplace_back(b, a, 1.0);
      }
      Eigen::SparseMatrix<double> B(num_vars_, num_vars_);
      B.setFromTriplets(pattern.begin(), pattern.end());
      Eigen::PermutationMatrix<Eigen::Dynamic, Eigen::Dynamic, int> pinv;
      Eigen::AMDOrdering<int>()(B, pinv);
      const Eigen::PermutationMatrix<Eigen::Dynamic, Eigen::Dynamic, int> perm = pinv.inverse();  // old->new
      for (int& v : var_of_node_)
        if (v >= 0) v = perm.indices()[v];
    }
    // Lower block pattern of H per column (rows > column), then the symbolic factorisation: column j of L
    // holds the rows of H's column j and those of its children in the elimination tree (parent = first row).
    std::vector<std::vector<int>> lower(num_vars_);
    for (const auto& [i, j] : pairs) {
      const int a = var_of_node_[i], b = var_of_node_[j];
      if (a >= 0 && b >= 0 && a != b) lower[std::min(a, b)].push_back(std::max(a, b));
    }
    std::vector<std::vector<int>> children(num_vars_);
    std::vector<int> mark(num_vars_, -1);
    col_start_.assign(num_vars_ + 1, 0);
    rows_.clear();
    std::vector<std::vector<int>> col_rows(num_vars_);
    for (int j = 0; j < num_vars_; ++j) {
      std::vector<int>& s = col_rows[j];
      mark[j] = j;
      auto add = [&](int r) {
        if (mark[r] != j) mark[r] = j, s.push_back(r);
      };
      for (int r : lower[j]) add(r);
      for (int c : children[j])
        for (int r : col_rows[c])
          if (r != j) add(r);
      std::sort(s.begin(), s.end());
      if (!s.empty()) children[s.front()].push_back(j);
    }
    for (int j = 0; j < num_vars_; ++j) {
      col_start_[j + 1] = col_start_[j] + 1 + static_cast<int>(col_rows[j].size());
      rows_.push_back(j);  // the diagonal block first
      rows_.insert(rows_.end(), col_rows[j].begin(), col_rows[j].end());
    }
    auto find = [&](int r, int c) {  // index of block (r, c), r ≥ c, in column c
      return col_start_[c] + static_cast<int>(std::lower_bound(rows_.begin() + col_start_[c] + 1,
                                                               rows_.begin() + col_start_[c + 1], r) -
                                              (rows_.begin() + col_start_[c])) *
                                 (r != c);
    };
    pair_blocks_.assign(pairs.size(), {});
    for (size_t e = 0; e < pairs.size(); ++e) {
      const int a = var_of_node_[pairs[e].first], b = var_of_node_[pairs[e].second];
      PairBlocks& pb = pair_blocks_[e];
      pb.a = a, pb.b = b;
      if (a >= 0) pb.ii = find(a, a);
      if (b >= 0) pb.jj = find(b, b);
      if (a >= 0 && b >= 0 && a != b) {
        pb.ij = find(std::max(a, b), std::min(a, b));
        pb.ij_transposed = a < b;  // the stored lower block (b, a) is H_ijᵀ
      }
    }
    H_.assign(rows_.size(), Block::Zero());
    L_.assign(rows_.size(), Block::Zero());
    g_.resize(D * num_vars_);
    h_diag_.resize(D * num_vars_);
  }

  int num_vars() const { return num_vars_; }
  int var_of_node(int node) const { return var_of_node_[node]; }

  void SetZero() {
    std::fill(H_.begin(), H_.end(), Block::Zero());
    g_.setZero();
  }
  // Adds pair e's blocks: H_ii, H_ij (= H_jiᵀ), H_jj and the gradient parts g_i, g_j (fixed nodes dropped).
  void AddPair(size_t e, const Block& Hii, const Block& Hij, const Block& Hjj, const Vec& gi, const Vec& gj) {
    const PairBlocks& pb = pair_blocks_[e];
    if (pb.a >= 0) {
      H_[pb.ii] += Hii;
      g_.template segment<D>(D * pb.a) += gi;
    }
    if (pb.b >= 0) {
      H_[pb.jj] += Hjj;
      g_.template segment<D>(D * pb.b) += gj;
    }
    if (pb.ij >= 0) {
      if (pb.ij_transposed)
        H_[pb.ij] += Hij.transpose();
      else
        H_[pb.ij] += Hij;
    }
  }
  Eigen::VectorXd& g() { return g_; }
  // Call once after assembly: remembers diag H for the damping.
  void FinishAssembly() {
    for (int v = 0; v < num_vars_; ++v) h_diag_.template segment<D>(D * v) = H_[col_start_[v]].diagonal();
  }
  // Factorises H + λ |diag H| (entries floored at 1e-9; |·| so that a large λ also repairs an indefinite
  // Newton Hessian) as L Lᵀ with D×D blocks
  // (right-looking); false unless positive definite.
  bool Factorize(double lambda) {
    L_ = H_;
    for (int v = 0; v < num_vars_; ++v)
      for (int c = 0; c < D; ++c)
        L_[col_start_[v]](c, c) = h_diag_[D * v + c] + lambda * std::max(std::abs(h_diag_[D * v + c]), 1e-9);
    for (int j = 0; j < num_vars_; ++j) {
      const int p0 = col_start_[j], p1 = col_start_[j + 1];
      Eigen::LLT<Block> llt(L_[p0]);
      if (llt.info() != Eigen::Success) return false;
      L_[p0] = llt.matrixL();
      const Block Linv_T = llt.matrixL().solve(Block::Identity()).transpose();  // L_jj^{-T}
      for (int p = p0 + 1; p < p1; ++p) L_[p] = L_[p] * Linv_T;
      // Schur update of the trailing columns: block (r_p, r_q) −= L_pj L_qjᵀ for q ≤ p.
      for (int q = p0 + 1; q < p1; ++q) {
        const int c = rows_[q];
        const Block Lq_T = L_[q].transpose();
        int t = col_start_[c];  // walks column c's sorted rows alongside
        for (int p = q; p < p1; ++p) {
          const int r = rows_[p];
          while (rows_[t] < r) ++t;
          L_[t].noalias() -= L_[p] * Lq_T;
        }
      }
    }
    return true;
  }
  Eigen::VectorXd Solve(const Eigen::VectorXd& rhs) const {
    Eigen::VectorXd x = rhs;
    for (int j = 0; j < num_vars_; ++j) {  // L y = b
      const int p0 = col_start_[j];
      const Vec y = L_[p0].template triangularView<Eigen::Lower>().solve(Vec(x.template segment<D>(D * j)));
      x.template segment<D>(D * j) = y;
      for (int p = p0 + 1; p < col_start_[j + 1]; ++p) x.template segment<D>(D * rows_[p]) -= L_[p] * y;
    }
    for (int j = num_vars_ - 1; j >= 0; --j) {  // Lᵀ x = y
      const int p0 = col_start_[j];
      Vec s = x.template segment<D>(D * j);
      for (int p = p0 + 1; p < col_start_[j + 1]; ++p)
        s -= L_[p].transpose() * x.template segment<D>(D * rows_[p]);
      x.template segment<D>(D * j) = L_[p0].template triangularView<Eigen::Lower>().transpose().solve(s);
    }
    return x;
  }

 private:
  struct PairBlocks {
    int a = -1, b = -1;             // variables of the two nodes (−1 when fixed)
    int ii = -1, jj = -1, ij = -1;  // block indices in the lower pattern
    bool ij_transposed = false;
  };
  std::vector<int> var_of_node_;
  int num_vars_ = 0;
  std::vector<int> col_start_, rows_;  // block compressed columns of L (diagonal first, then sorted rows)
  std::vector<Block, Eigen::aligned_allocator<Block>> H_, L_;
  std::vector<PairBlocks> pair_blocks_;
  Eigen::VectorXd g_, h_diag_;
};

// Levenberg–Marquardt over a graph whose nodes are `Problem::State`s. The problem provides
//   double Linearize(const std::vector<State>&, BlockSparseSystem<D>&)  // SetZero, AddPair…; returns cost
//   double Cost(const std::vector<State>&)
//   State Retract(const State&, const Eigen::Matrix<double, D, 1>&)     // right perturbation
// `sys` must have been built on the problem's pattern; `nodes` is updated in place with the best poses.
template <int D, class Problem>
PgoSummary MinimizeLevenbergMarquardt(Problem& problem, BlockSparseSystem<D>& sys,
                                      std::vector<typename Problem::State>& nodes, const PgoConfig& cfg) {
  PgoSummary sum;
  double cost = problem.Linearize(nodes, sys);
  sys.FinishAssembly();
  sum.initial_cost = sum.final_cost = cost;
  if (cost <= 1e-30) {
    sum.status = PgoStatus::kConverged;
    sum.message = "already consistent (zero cost)";
    return sum;
  }
  double lambda = cfg.lambda_init;
  std::vector<typename Problem::State> candidate(nodes.size());
  sum.status = PgoStatus::kMaxIterations;
  sum.message = "reached max_iterations";
  while (sum.iterations < cfg.max_iterations) {
    ++sum.iterations;
    Eigen::VectorXd delta;
    bool solved = sys.Factorize(lambda);
    if (solved) {
      delta = sys.Solve(-sys.g());
      solved = delta.allFinite();
    }
    if (solved) {
      for (size_t k = 0; k < nodes.size(); ++k) {
        const int v = sys.var_of_node(static_cast<int>(k));
        candidate[k] = v < 0 ? nodes[k] : problem.Retract(nodes[k], delta.template segment<D>(D * v));
      }
      const double new_cost = problem.Cost(candidate);
      const double max_step = delta.template lpNorm<Eigen::Infinity>();
      if (std::isfinite(new_cost) && new_cost < cost) {
        nodes.swap(candidate);
        const double rel = (cost - new_cost) / cost;
        cost = new_cost;
        ++sum.accepted_steps;
        lambda = std::max(lambda * cfg.lambda_down, 1e-15);
        if (rel < cfg.function_tolerance || max_step < cfg.step_tolerance || cost <= 1e-30) {
          sum.status = PgoStatus::kConverged;
          sum.message = strformat("converged: relative cost decrease %.3g, max step %.3g", rel, max_step);
          break;
        }
        problem.Linearize(nodes, sys);
        sys.FinishAssembly();
        continue;
      }
      if (max_step < cfg.step_tolerance) {
        sum.status = PgoStatus::kConverged;
        sum.message = strformat("converged: no decrease at step %.3g", max_step);
        break;
      }
      // No decrease, and no increase beyond round-off either: at the minimum (raising λ would only shrink
      // the step, one factorisation each).
      if (std::isfinite(new_cost) && new_cost - cost <= cfg.function_tolerance * cost) {
        sum.status = PgoStatus::kConverged;
        sum.message =
            strformat("converged: the step changes the cost by %.3g (relative)", (new_cost - cost) / cost);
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
