#include "surecore/chordal_init.h"

#include <Eigen/Cholesky>
#include <numeric>

#include "surecore/block_lm.h"

namespace sure::core {
namespace {

int find_root(std::vector<int>& parent, int k) {
  while (parent[k] != k) k = parent[k] = parent[parent[k]];
  return k;
}

// Solves one linear least-squares problem on the graph whose residual per edge is x_j − A_ij x_i − b_ij with
// weight w_ij (x ∈ R^D, A_ij a D×D matrix with A_ij A_ijᵀ = I, the anchor's value given), for `rhs` columns
// at once: result[k].col(c) is node k's value for right-hand side c.
template <int D>
bool SolveGraphLeastSquares(const BlockPattern& pattern, int num_nodes,
                            const std::vector<std::pair<int, int>>& pairs,
                            const std::vector<Eigen::Matrix<double, D, D>>& A,
                            const std::vector<Eigen::MatrixXd>& b, const std::vector<double>& w, int anchor,
                            const Eigen::MatrixXd& anchor_value, std::vector<Eigen::MatrixXd>* result) {
  using Block = Eigen::Matrix<double, D, D>;
  using Vec = Eigen::Matrix<double, D, 1>;
  BlockSparseSystem<D> sys;
  sys.Build(pattern);
  sys.SetZero();
  // J_i = −A_ij, J_j = I:  H_ii = w A Aᵀ = w I, H_jj = w I, H_ij = J_iᵀ w J_j = −w A_ijᵀ.
  for (size_t e = 0; e < pairs.size(); ++e)
    sys.AddPair(e, w[e] * Block::Identity(), -w[e] * A[e].transpose(), w[e] * Block::Identity(), Vec::Zero(),
                Vec::Zero());
  sys.FinishAssembly();
  if (!sys.Factorize(0.0)) return false;
  const int cols = static_cast<int>(anchor_value.cols());
  result->assign(num_nodes, Eigen::MatrixXd::Zero(D, cols));
  (*result)[anchor] = anchor_value;
  for (int c = 0; c < cols; ++c) {
    // Gradient at x = 0 (free nodes) with the anchor at its value: g = Σ J_eᵀ w r_e(0).
    Eigen::VectorXd g = Eigen::VectorXd::Zero(D * sys.num_vars());
    for (size_t e = 0; e < pairs.size(); ++e) {
      const auto [i, j] = pairs[e];
      const Vec xi = i == anchor ? Vec(anchor_value.col(c)) : Vec::Zero();
      const Vec xj = j == anchor ? Vec(anchor_value.col(c)) : Vec::Zero();
      const Vec r = xj - A[e] * xi - b[e].col(c);
      if (const int a = sys.var_of_node(i); a >= 0)
        g.template segment<D>(D * a) -= w[e] * A[e].transpose() * r;
      if (const int v = sys.var_of_node(j); v >= 0) g.template segment<D>(D * v) += w[e] * r;
    }
    const Eigen::VectorXd x = sys.Solve(-g);
    if (!x.allFinite()) return false;
    for (int k = 0; k < num_nodes; ++k)
      if (const int v = sys.var_of_node(k); v >= 0) (*result)[k].col(c) = x.template segment<D>(D * v);
  }
  return true;
}

}  // namespace

bool IsotropicWeights(const Eigen::Matrix3d& info_tt, const Eigen::Matrix3d& info_rr, double* tau,
                      double* kappa) {
  const Eigen::LLT<Eigen::Matrix3d> lt(info_tt), lr(info_rr);
  if (lt.info() != Eigen::Success || lr.info() != Eigen::Success) return false;
  const double tr_t = lt.solve(Eigen::Matrix3d::Identity()).trace();
  const double tr_r = lr.solve(Eigen::Matrix3d::Identity()).trace();
  *tau = 3.0 / tr_t;
  *kappa = 3.0 / (2.0 * tr_r);
  return std::isfinite(*tau) && std::isfinite(*kappa) && *tau > 0 && *kappa > 0;
}

Status ChordalInitialization(const std::vector<RelativeMotion>& edges, int anchor, bool estimate_scale,
                             std::vector<Sim3>* poses) {
  const int n = static_cast<int>(poses->size());
  if (anchor < 0 || anchor >= n) return Status::Error(strformat("anchor %d outside [0, %d)", anchor, n));
  std::vector<int> parent(n);
  std::iota(parent.begin(), parent.end(), 0);
  std::vector<std::pair<int, int>> pairs;
  pairs.reserve(edges.size());
  for (size_t e = 0; e < edges.size(); ++e) {
    const RelativeMotion& m = edges[e];
    if (m.i < 0 || m.j < 0 || m.i >= n || m.j >= n || m.i == m.j)
      return Status::Error(
          strformat("edge %zu joins nodes %d and %d; expected two distinct ids in [0, %d)", e, m.i, m.j, n));
    if (!(m.kappa > 0) || !(m.tau > 0) || !(m.w_scale > 0) || !std::isfinite(m.kappa + m.tau + m.w_scale))
      return Status::Error(strformat("edge %zu (%d -> %d) has a non-positive weight", e, m.i, m.j));
    parent[find_root(parent, m.i)] = find_root(parent, m.j);
    pairs.emplace_back(m.i, m.j);
  }
  for (int k = 0; k < n; ++k)
    if (find_root(parent, k) != find_root(parent, anchor))
      return Status::Error(strformat("node %d is not connected to the anchor %d", k, anchor));
  if (n == 1) return Status::Ok();
  const Sim3 T0 = (*poses)[anchor];
  const size_t m = edges.size();
  std::vector<bool> fixed(n, false);
  fixed[anchor] = true;
  const BlockPattern pattern = BuildBlockPattern(pairs, fixed);  // shared by the three solves
  std::vector<double> w(m);

  // Rotations: row r of R_j − R_i R_ij is x_j − R_ijᵀ x_i with x_k = row r of R_k (as a column).
  std::vector<Eigen::Matrix3d> A3(m);
  std::vector<Eigen::MatrixXd> b3(m, Eigen::MatrixXd::Zero(3, 3));
  for (size_t e = 0; e < m; ++e) A3[e] = edges[e].i_T_j.R.transpose(), w[e] = edges[e].kappa;
  std::vector<Eigen::MatrixXd> rows;
  if (!SolveGraphLeastSquares<3>(pattern, n, pairs, A3, b3, w, anchor, Eigen::MatrixXd(T0.R.transpose()),
                                 &rows))
    return Status::Error("the chordal rotation system could not be factorised");
  std::vector<Sim3> out(n);
  for (int k = 0; k < n; ++k)
    out[k].R = k == anchor ? T0.R : so3_orthonormalize(Eigen::Matrix3d(rows[k].transpose()));

  // Log-scales.
  if (estimate_scale) {
    std::vector<Eigen::Matrix<double, 1, 1>> A1(m, Eigen::Matrix<double, 1, 1>::Identity());
    std::vector<Eigen::MatrixXd> b1(m);
    for (size_t e = 0; e < m; ++e) {
      b1[e] = Eigen::MatrixXd::Constant(1, 1, std::log(edges[e].i_T_j.s));
      w[e] = edges[e].w_scale;
    }
    std::vector<Eigen::MatrixXd> ls;
    if (!SolveGraphLeastSquares<1>(pattern, n, pairs, A1, b1, w, anchor,
                                   Eigen::MatrixXd::Constant(1, 1, std::log(T0.s)), &ls))
      return Status::Error("the log-scale system could not be factorised");
    for (int k = 0; k < n; ++k) out[k].s = k == anchor ? T0.s : std::exp(ls[k](0, 0));
  }

  // Translations: per coordinate, t_j − t_i − s_i R_i t_ij (one Laplacian, three right-hand sides).
  std::vector<Eigen::Matrix<double, 1, 1>> A1(m, Eigen::Matrix<double, 1, 1>::Identity());
  std::vector<Eigen::MatrixXd> bt(m);
  for (size_t e = 0; e < m; ++e) {
    const Sim3& Ti = out[edges[e].i];
    bt[e] = (Ti.s * (Ti.R * edges[e].i_T_j.t)).transpose();
    w[e] = edges[e].tau;
  }
  std::vector<Eigen::MatrixXd> ts;
  if (!SolveGraphLeastSquares<1>(pattern, n, pairs, A1, bt, w, anchor, Eigen::MatrixXd(T0.t.transpose()),
                                 &ts))
    return Status::Error("the chordal translation system could not be factorised");
  for (int k = 0; k < n; ++k) out[k].t = k == anchor ? T0.t : Eigen::Vector3d(ts[k].transpose());
  *poses = std::move(out);
  return Status::Ok();
}

Status ChordalInitialization(PoseGraph* graph, bool estimate_scale) {
  int anchor = -1;
  for (int k = 0; k < graph->num_nodes() && anchor < 0; ++k)
    if (graph->fixed(k)) anchor = k;
  if (anchor < 0) return Status::Error("no fixed node to anchor the graph");
  std::vector<RelativeMotion> m;
  m.reserve(graph->edges().size());
  for (size_t e = 0; e < graph->edges().size(); ++e) {
    const PoseGraphEdge& ed = graph->edges()[e];
    RelativeMotion r{ed.i, ed.j, ed.i_T_j, 1, 1, ed.information(6, 6)};
    if (!IsotropicWeights(ed.information.topLeftCorner<3, 3>(), ed.information.block<3, 3>(3, 3), &r.tau,
                          &r.kappa))
      return Status::Error(
          strformat("edge %zu (%d -> %d): information blocks not positive definite", e, ed.i, ed.j));
    if (!estimate_scale) r.w_scale = 1.0;
    m.push_back(r);
  }
  std::vector<Sim3> poses(graph->nodes());
  SURE_CORE_RETURN_IF_ERROR(ChordalInitialization(m, anchor, estimate_scale, &poses));
  for (int k = 0; k < graph->num_nodes(); ++k) graph->SetNode(k, poses[k]);
  return Status::Ok();
}

}  // namespace sure::core
