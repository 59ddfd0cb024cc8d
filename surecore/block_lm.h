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
#include <span>
#include <utility>
#include <vector>

#include "kernels/registry.h"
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
  int factorizations = 0;     // numeric factorisations (chord steps reuse the last one)
  double initial_cost = 0.0;  // the problem's cost before (pose_graph.h: ½ Σ rᵀΩr)
  double final_cost = 0.0;    // ... and after
  std::string message;        // why it stopped, in words
  bool ok() const { return status == PgoStatus::kConverged || status == PgoStatus::kMaxIterations; }
};

const char* ToString(PgoStatus status);

// The symbolic part, independent of the block size D: which nodes are unknowns, the AMD ordering, L's block
// pattern and where each pair's blocks go. Built once per graph structure and shared by systems of any D
// (the chordal initialisation solves D = 3 and D = 1 systems on the pattern of the D = 6 optimisation).
struct BlockPattern {
  struct PairBlocks {
    int a = -1, b = -1;             // variables of the two nodes (−1 when fixed)
    int ii = -1, jj = -1, ij = -1;  // indices of H's blocks (h_block) the pair adds to
    bool ij_transposed = false;     // the stored lower block is H_ijᵀ
  };
  std::vector<int> var_of_node;
  int num_vars = 0;
  std::vector<int> col_start, rows;  // block compressed columns of L (diagonal first, then sorted rows)
  std::vector<int> h_block;          // L's block index of each block of H's lower pattern (diagonals first)
  std::vector<PairBlocks> pair_blocks;
};
// Pattern of the graph: `fixed[k]` nodes are left out of the unknowns; pairs are (i, j) node ids.
BlockPattern BuildBlockPattern(const std::vector<std::pair<int, int>>& pairs, const std::vector<bool>& fixed);

// C −= A Bᵀ for column-major D×D blocks, the Schur update that is most of a factorisation's time. A
// registry family like the kernels' (kernels/registry.h), one table per D, best first: AVX2 + FMA
// (block_lm_avx2.cpp, D ≥ 3), then the reference on Eigen's product. The active ISA level (SURE_ISA,
// kernels::set_isa) and SURE_KERNELS choose, as for every kernel. The two differ by the last bits of the
// rounding (FMA: each of the D products rounded once with its sum instead of twice), never between runs of
// one variant.
using SubtractABtFn = void (*)(double* C, const double* A, const double* B);
template <int D>
std::span<const kernels::FnVariant<SubtractABtFn>> SubtractABtVariants();  // D = 1, 3, 6, 7
// The variant a factorisation runs now.
template <int D>
const kernels::FnVariant<SubtractABtFn>& SelectSubtractABt() {
  return *kernels::select_variant(SubtractABtVariants<D>());
}

template <int D>
class BlockSparseSystem {
 public:
  using Block = Eigen::Matrix<double, D, D>;
  using Vec = Eigen::Matrix<double, D, 1>;

  void Build(const std::vector<std::pair<int, int>>& pairs, const std::vector<bool>& fixed) {
    Build(BuildBlockPattern(pairs, fixed));
  }
  // H holds only its own blocks (a few per edge); L, with the fill, is written by Factorize.
  void Build(BlockPattern pattern) {
    p_ = std::move(pattern);
    H_.assign(p_.h_block.size(), Block::Zero());
    L_.assign(p_.rows.size(), Block::Zero());
    g_.resize(D * p_.num_vars);
    h_diag_.resize(D * p_.num_vars);
  }

  int num_vars() const { return p_.num_vars; }
  int var_of_node(int node) const { return p_.var_of_node[node]; }

  void SetZero() {
    std::fill(H_.begin(), H_.end(), Block::Zero());
    g_.setZero();
  }
  // Adds pair e's blocks: H_ii, H_ij (= H_jiᵀ), H_jj and the gradient parts g_i, g_j (fixed nodes dropped).
  void AddPair(size_t e, const Block& Hii, const Block& Hij, const Block& Hjj, const Vec& gi, const Vec& gj) {
    const BlockPattern::PairBlocks& pb = p_.pair_blocks[e];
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
    for (int v = 0; v < p_.num_vars; ++v) h_diag_.template segment<D>(D * v) = H_[v].diagonal();
  }
  // Factorises H + λ |diag H| (entries floored at 1e-9; |·| so that a large λ also repairs an indefinite
  // Newton Hessian) as L Lᵀ with D×D blocks
  // (right-looking); false unless positive definite.
  bool Factorize(double lambda) {
    const std::vector<int>&col_start = p_.col_start, &rows = p_.rows;
    std::fill(L_.begin(), L_.end(), Block::Zero());
    const SubtractABtFn subtract_abt = SelectSubtractABt<D>().fn;  // chosen once per factorisation
    for (size_t h = 0; h < H_.size(); ++h) L_[p_.h_block[h]] = H_[h];
    for (int v = 0; v < p_.num_vars; ++v)
      for (int c = 0; c < D; ++c)
        L_[col_start[v]](c, c) = h_diag_[D * v + c] + lambda * std::max(std::abs(h_diag_[D * v + c]), 1e-9);
    for (int j = 0; j < p_.num_vars; ++j) {
      const int p0 = col_start[j], p1 = col_start[j + 1];
      Eigen::LLT<Block> llt(L_[p0]);
      if (llt.info() != Eigen::Success) return false;
      L_[p0] = llt.matrixL();
      const Block Linv_T = llt.matrixL().solve(Block::Identity()).transpose();  // L_jj^{-T}
      for (int p = p0 + 1; p < p1; ++p) L_[p] = L_[p] * Linv_T;
      // Schur update of the trailing columns: block (r_p, r_q) −= L_pj L_qjᵀ for q ≤ p.
      for (int q = p0 + 1; q < p1; ++q) {
        const int c = rows[q];
        int t = col_start[c];  // walks column c's sorted rows alongside
        for (int p = q; p < p1; ++p) {
          const int r = rows[p];
          while (rows[t] < r) ++t;
          subtract_abt(L_[t].data(), L_[p].data(), L_[q].data());
        }
      }
    }
    return true;
  }
  Eigen::VectorXd Solve(const Eigen::VectorXd& rhs) const {
    Eigen::VectorXd x = rhs;
    const std::vector<int>&col_start = p_.col_start, &rows = p_.rows;
    for (int j = 0; j < p_.num_vars; ++j) {  // L y = b
      const int p0 = col_start[j];
      const Vec y = L_[p0].template triangularView<Eigen::Lower>().solve(Vec(x.template segment<D>(D * j)));
      x.template segment<D>(D * j) = y;
      for (int p = p0 + 1; p < col_start[j + 1]; ++p) x.template segment<D>(D * rows[p]) -= L_[p] * y;
    }
    for (int j = p_.num_vars - 1; j >= 0; --j) {  // Lᵀ x = y
      const int p0 = col_start[j];
      Vec s = x.template segment<D>(D * j);
      for (int p = p0 + 1; p < col_start[j + 1]; ++p)
        s -= L_[p].transpose() * x.template segment<D>(D * rows[p]);
      x.template segment<D>(D * j) = L_[p0].template triangularView<Eigen::Lower>().transpose().solve(s);
    }
    return x;
  }

 private:
  BlockPattern p_;
  std::vector<Block, Eigen::aligned_allocator<Block>> H_, L_;  // H: its own blocks; L: with the fill
  Eigen::VectorXd g_, h_diag_;
};

// Levenberg–Marquardt over a graph whose nodes are `Problem::State`s. The problem provides
//   double Linearize(const std::vector<State>&, BlockSparseSystem<D>&)  // SetZero, AddPair…; returns cost
//   double Cost(const std::vector<State>&)
//   State Retract(const State&, const Eigen::Matrix<double, D, 1>&)     // right perturbation
// `sys` must have been built on the problem's pattern; `nodes` is updated in place with the best poses.
// With cfg.reuse_factorization_below > 0, an accepted step that lowered the cost by less than that (relative)
// is followed by a step from the same factorisation and the new gradient (a chord step: no factorisation;
// near the optimum the Hessian barely changes); kept only if it lowers the cost, else the iteration
// factorises as usual, and chord steps go on only while each gains at most ¼ of the one before.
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
  bool chord = false;   // this iteration reuses the last factorisation
  double last_rel = 0;  // relative decrease of the last accepted step
  std::vector<typename Problem::State> candidate(nodes.size());
  sum.status = PgoStatus::kMaxIterations;
  sum.message = "reached max_iterations";
  while (sum.iterations < cfg.max_iterations) {
    ++sum.iterations;
    Eigen::VectorXd delta;
    bool solved = chord || (++sum.factorizations, sys.Factorize(lambda));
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
        if (!chord) lambda = std::max(lambda * cfg.lambda_down, 1e-15);
        if (rel < cfg.function_tolerance || max_step < cfg.step_tolerance || cost <= 1e-30) {
          sum.status = PgoStatus::kConverged;
          sum.message = strformat("converged: relative cost decrease %.3g, max step %.3g", rel, max_step);
          break;
        }
        // Chord steps converge linearly: go on with them only while each gains at most a quarter of the
        // step before it (else a fresh factorisation is worth its cost).
        chord = rel < cfg.reuse_factorization_below && (!chord || rel <= 0.25 * last_rel);
        last_rel = rel;
        problem.Linearize(nodes, sys);
        sys.FinishAssembly();
        continue;
      }
      if (chord) {  // the old factorisation no longer helps: factorise at this point
        chord = false;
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
    chord = false;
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
