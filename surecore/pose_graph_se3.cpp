#include "surecore/pose_graph_se3.h"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>

#include "surecore/chordal_init.h"

namespace sure::core {

ChordalResidual ChordalEdgeResidual(const Eigen::Isometry3d& world_T_i, const Eigen::Isometry3d& world_T_j,
                                    const Eigen::Isometry3d& i_T_j, double tau, double kappa,
                                    ChordalJacobian* d_r_d_i, ChordalJacobian* d_r_d_j) {
  const double sk = std::sqrt(kappa), st = std::sqrt(tau);
  const Eigen::Matrix3d Ri = world_T_i.linear(), Rj = world_T_j.linear(), Rij = i_T_j.linear();
  const Eigen::Vector3d tij = i_T_j.translation();
  ChordalResidual r;
  Eigen::Map<Eigen::Matrix3d>(r.data()) = sk * (Rj - Ri * Rij);
  r.tail<3>() = st * (world_T_j.translation() - world_T_i.translation() - Ri * tij);
  if (d_r_d_i) {
    d_r_d_i->setZero();
    // ∂/∂ω_i: −R_i ω^ R_ij (rotation), R_i t_ij^ (translation); ∂/∂ν_i: −R_i.
    for (int k = 0; k < 3; ++k) {
      const Eigen::Matrix3d d = -sk * (Ri * hat(Eigen::Vector3d::Unit(k)) * Rij);
      d_r_d_i->block<9, 1>(0, 3 + k) = Eigen::Map<const Eigen::Matrix<double, 9, 1>>(d.data());
    }
    d_r_d_i->block<3, 3>(9, 0) = -st * Ri;
    d_r_d_i->block<3, 3>(9, 3) = st * Ri * hat(tij);
  }
  if (d_r_d_j) {
    d_r_d_j->setZero();
    for (int k = 0; k < 3; ++k) {
      const Eigen::Matrix3d d = sk * (Rj * hat(Eigen::Vector3d::Unit(k)));
      d_r_d_j->block<9, 1>(0, 3 + k) = Eigen::Map<const Eigen::Matrix<double, 9, 1>>(d.data());
    }
    d_r_d_j->block<3, 3>(9, 0) = st * Rj;
  }
  return r;
}

void ChordalEdgeCurvature(const Eigen::Isometry3d& world_T_i, const Eigen::Isometry3d& world_T_j,
                          const Eigen::Isometry3d& i_T_j, double tau, double kappa, const ChordalResidual& r,
                          Eigen::Matrix3d* S_i, Eigen::Matrix3d* S_j) {
  // ∂²Exp(ω)/∂ω_a∂ω_b at 0 = ½(E_a E_b + E_b E_a) = ½(e_a e_bᵀ + e_b e_aᵀ) − δ_ab I, so ⟨A, that⟩ =
  // sym(A)_ab − δ_ab tr(A) for any 3×3 A.
  auto contract = [](const Eigen::Matrix3d& A) -> Eigen::Matrix3d {
    return 0.5 * (A + A.transpose()) - A.trace() * Eigen::Matrix3d::Identity();
  };
  const double sk = std::sqrt(kappa), st = std::sqrt(tau);
  const Eigen::Map<const Eigen::Matrix3d> Rr(r.data());
  const Eigen::Matrix3d Ri = world_T_i.linear(), Rj = world_T_j.linear(), Rij = i_T_j.linear();
  // Rotation term: + R_j Exp(ω_j), − R_i Exp(ω_i) R_ij.
  *S_j = sk * contract(Rj.transpose() * Rr);
  *S_i = -sk * contract(Ri.transpose() * Rr * Rij.transpose());
  // Translation term: − R_i Exp(ω_i) t_ij; ⟨r_t, R_i X t_ij⟩ = uᵀ X v with u = R_iᵀ r_t, v = t_ij.
  const Eigen::Vector3d u = Ri.transpose() * r.tail<3>(), v = i_T_j.translation();
  *S_i -= st * (0.5 * (u * v.transpose() + v * u.transpose()) - u.dot(v) * Eigen::Matrix3d::Identity());
}

Vector6d G2oEdgeError(const Eigen::Isometry3d& world_T_i, const Eigen::Isometry3d& world_T_j,
                      const Eigen::Isometry3d& i_T_j) {
  const Eigen::Isometry3d delta = i_T_j.inverse() * world_T_i.inverse() * world_T_j;
  Eigen::Quaterniond q(delta.linear());
  q.normalize();
  if (q.w() < 0) q.coeffs() = -q.coeffs();
  Vector6d e;
  e << delta.translation(), q.x(), q.y(), q.z();
  return e;
}

Eigen::Isometry3d Se3Retract(const Eigen::Isometry3d& T, const Vector6d& delta) {
  Eigen::Isometry3d out;
  out.linear() = Eigen::Quaterniond(T.linear() * so3_exp(delta.tail<3>())).normalized().toRotationMatrix();
  out.translation() = T.translation() + T.linear() * delta.head<3>();
  return out;
}

namespace {

struct EdgeWeights {
  double tau = 0, kappa = 0;
};

bool finite_pose(const Eigen::Isometry3d& T) {
  return T.matrix().allFinite();
}

double min_eigenvalue(const Matrix6d& O) {
  return Eigen::SelfAdjointEigenSolver<Matrix6d>(O, Eigen::EigenvaluesOnly).eigenvalues()(0);
}

std::vector<EdgeWeights> chordal_weights(const Se3Graph& g) {
  std::vector<EdgeWeights> w(g.edges.size());
  for (size_t e = 0; e < g.edges.size(); ++e) {
    const Matrix6d& O = g.edges[e].information;
    IsotropicWeights(O.topLeftCorner<3, 3>(), O.bottomRightCorner<3, 3>(), &w[e].tau, &w[e].kappa);
  }
  return w;
}

// Gauss–Newton while it makes progress, then Newton (the curvature S added) once a step lowers F by less than
// 0.1 %: far from the optimum the exact Hessian can be indefinite (from the file's odometry vertices), near
// it Newton converges quadratically where Gauss–Newton crawls.
struct ChordalProblem {
  using State = Eigen::Isometry3d;
  const std::vector<Se3Edge>& edges;
  const std::vector<EdgeWeights>& w;
  double last_cost = std::numeric_limits<double>::infinity();
  bool newton = false;

  double Linearize(const std::vector<State>& nodes, BlockSparseSystem<6>& sys) {
    const double cost_now = Cost(nodes);
    if (std::isfinite(last_cost) && last_cost - cost_now < 1e-3 * last_cost) newton = true;
    last_cost = cost_now;
    sys.SetZero();
    double cost = 0;
    ChordalJacobian Ji, Jj;
    for (size_t e = 0; e < edges.size(); ++e) {
      const Se3Edge& ed = edges[e];
      const ChordalResidual r =
          ChordalEdgeResidual(nodes[ed.i], nodes[ed.j], ed.i_T_j, w[e].tau, w[e].kappa, &Ji, &Jj);
      cost += r.squaredNorm();
      // lazyProduct: these 12-deep products are too small for Eigen's blocked GEMM, which it would pick.
      Matrix6d Hii = Ji.transpose().lazyProduct(Ji), Hjj = Jj.transpose().lazyProduct(Jj);
      if (newton) {
        Eigen::Matrix3d Si, Sj;
        ChordalEdgeCurvature(nodes[ed.i], nodes[ed.j], ed.i_T_j, w[e].tau, w[e].kappa, r, &Si, &Sj);
        Hii.bottomRightCorner<3, 3>() += Si;
        Hjj.bottomRightCorner<3, 3>() += Sj;
      }
      sys.AddPair(e, Hii, Ji.transpose().lazyProduct(Jj), Hjj, Ji.transpose().lazyProduct(r),
                  Jj.transpose().lazyProduct(r));
    }
    return cost;
  }
  double Cost(const std::vector<State>& nodes) const {
    double cost = 0;
    for (size_t e = 0; e < edges.size(); ++e) {
      const Se3Edge& ed = edges[e];
      cost += ChordalEdgeResidual(nodes[ed.i], nodes[ed.j], ed.i_T_j, w[e].tau, w[e].kappa).squaredNorm();
    }
    return cost;
  }
  State Retract(const State& T, const Vector6d& d) const { return Se3Retract(T, d); }
};

struct G2oProblem {
  using State = Eigen::Isometry3d;
  const std::vector<Se3Edge>& edges;

  double Linearize(const std::vector<State>& nodes, BlockSparseSystem<6>& sys) const {
    sys.SetZero();
    double cost = 0;
    constexpr double h = 1e-6;  // central differences of the right perturbation
    for (size_t e = 0; e < edges.size(); ++e) {
      const Se3Edge& ed = edges[e];
      const Vector6d r = G2oEdgeError(nodes[ed.i], nodes[ed.j], ed.i_T_j);
      cost += r.dot(ed.information * r);
      Matrix6d Ji, Jj;
      for (int k = 0; k < 6; ++k) {
        const Vector6d d = Vector6d::Unit(k) * h;
        Ji.col(k) = (G2oEdgeError(Se3Retract(nodes[ed.i], d), nodes[ed.j], ed.i_T_j) -
                     G2oEdgeError(Se3Retract(nodes[ed.i], -d), nodes[ed.j], ed.i_T_j)) /
                    (2 * h);
        Jj.col(k) = (G2oEdgeError(nodes[ed.i], Se3Retract(nodes[ed.j], d), ed.i_T_j) -
                     G2oEdgeError(nodes[ed.i], Se3Retract(nodes[ed.j], -d), ed.i_T_j)) /
                    (2 * h);
      }
      const Matrix6d JiT_O = Ji.transpose() * ed.information, JjT_O = Jj.transpose() * ed.information;
      sys.AddPair(e, JiT_O * Ji, JiT_O * Jj, JjT_O * Jj, JiT_O * r, JjT_O * r);
    }
    return cost;
  }
  double Cost(const std::vector<State>& nodes) const {
    double cost = 0;
    for (const Se3Edge& ed : edges) {
      const Vector6d r = G2oEdgeError(nodes[ed.i], nodes[ed.j], ed.i_T_j);
      cost += r.dot(ed.information * r);
    }
    return cost;
  }
  State Retract(const State& T, const Vector6d& d) const { return Se3Retract(T, d); }
};

std::vector<bool> gauge(const Se3Graph& g) {
  if (g.fixed.size() == g.nodes.size()) return g.fixed;
  std::vector<bool> f(g.nodes.size(), false);
  if (!f.empty()) f[0] = true;
  return f;
}

}  // namespace

Status ValidateSe3Graph(const Se3Graph& g, Se3Objective objective, int* bad_edge) {
  const int n = static_cast<int>(g.nodes.size());
  for (int k = 0; k < n; ++k)
    if (!finite_pose(g.nodes[k])) return Status::Error(strformat("node %d has a non-finite pose", k));
  for (size_t e = 0; e < g.edges.size(); ++e) {
    if (bad_edge) *bad_edge = static_cast<int>(e);
    const Se3Edge& ed = g.edges[e];
    if (ed.i < 0 || ed.j < 0 || ed.i >= n || ed.j >= n || ed.i == ed.j)
      return Status::Error(strformat("edge %zu joins nodes %d and %d; expected two distinct ids in [0, %d)",
                                     e, ed.i, ed.j, n));
    if (!finite_pose(ed.i_T_j) || !ed.information.allFinite())
      return Status::Error(
          strformat("edge %zu (%d -> %d) has a non-finite measurement or information", e, ed.i, ed.j));
    if (objective == Se3Objective::kChordal) {
      double tau, kappa;
      if (!IsotropicWeights(ed.information.topLeftCorner<3, 3>(), ed.information.bottomRightCorner<3, 3>(),
                            &tau, &kappa))
        return Status::Error(
            strformat("edge %zu (%d -> %d): the translation and rotation blocks of the "
                      "information matrix must be positive definite",
                      e, ed.i, ed.j));
    } else if (min_eigenvalue(ed.information) < -1e-12 * ed.information.norm()) {
      return Status::Error(strformat(
          "edge %zu (%d -> %d): the information matrix is not positive semidefinite", e, ed.i, ed.j));
    }
  }
  if (bad_edge) *bad_edge = -1;
  return Status::Ok();
}

double ObjectiveValue(const Se3Graph& g, Se3Objective objective) {
  if (objective == Se3Objective::kChordal) {
    const std::vector<EdgeWeights> w = chordal_weights(g);
    ChordalProblem problem{g.edges, w};
    return problem.Cost(g.nodes);
  }
  return G2oProblem{g.edges}.Cost(g.nodes);
}

std::vector<NonPositiveInformation> ProjectInformationToPsd(Se3Graph* g) {
  std::vector<NonPositiveInformation> out;
  for (size_t e = 0; e < g->edges.size(); ++e) {
    Matrix6d& O = g->edges[e].information;
    if (Eigen::LLT<Matrix6d>(O).info() == Eigen::Success) continue;
    const Eigen::SelfAdjointEigenSolver<Matrix6d> eig(O);
    out.push_back({static_cast<int>(e), eig.eigenvalues()(0)});
    O = eig.eigenvectors() * eig.eigenvalues().cwiseMax(0.0).asDiagonal() * eig.eigenvectors().transpose();
    O = 0.5 * (O + O.transpose());
  }
  return out;
}

Status ChordalInitialization(Se3Graph* g) {
  const std::vector<bool> fixed = gauge(*g);
  const int anchor = static_cast<int>(std::find(fixed.begin(), fixed.end(), true) - fixed.begin());
  if (anchor >= static_cast<int>(g->nodes.size())) return Status::Error("no fixed node to anchor the graph");
  const std::vector<EdgeWeights> w = chordal_weights(*g);
  std::vector<RelativeMotion> m(g->edges.size());
  for (size_t e = 0; e < m.size(); ++e)
    m[e] = {g->edges[e].i, g->edges[e].j, Sim3(g->edges[e].i_T_j), w[e].kappa, w[e].tau, 1.0};
  std::vector<Sim3> poses(g->nodes.size());
  poses[anchor] = Sim3(g->nodes[anchor]);
  SURE_CORE_RETURN_IF_ERROR(ChordalInitialization(m, anchor, false, &poses));
  for (size_t k = 0; k < poses.size(); ++k) g->nodes[k] = poses[k].isometry();
  return Status::Ok();
}

PgoSummary OptimizeSe3(Se3Graph* g, Se3Objective objective, const PgoConfig& cfg) {
  PgoSummary sum;
  if (Status st = ValidateSe3Graph(*g, objective); !st.ok()) {
    sum.message = st.message();
    return sum;
  }
  const std::vector<bool> fixed = gauge(*g);
  if (g->edges.empty() || std::find(fixed.begin(), fixed.end(), false) == fixed.end()) {
    sum.status = PgoStatus::kNoFreeNodes;
    sum.initial_cost = sum.final_cost = ObjectiveValue(*g, objective);
    sum.message = g->edges.empty() ? "no edges: poses unchanged" : "every node is fixed: poses unchanged";
    return sum;
  }
  std::vector<std::pair<int, int>> pairs;
  pairs.reserve(g->edges.size());
  for (const Se3Edge& e : g->edges) pairs.emplace_back(e.i, e.j);
  BlockSparseSystem<6> sys;
  sys.Build(pairs, fixed);
  if (objective == Se3Objective::kChordal) {
    const std::vector<EdgeWeights> w = chordal_weights(*g);
    ChordalProblem problem{g->edges, w};
    return MinimizeLevenbergMarquardt(problem, sys, g->nodes, cfg);
  }
  G2oProblem problem{g->edges};
  return MinimizeLevenbergMarquardt(problem, sys, g->nodes, cfg);
}

}  // namespace sure::core
