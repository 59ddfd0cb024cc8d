// SE(3) pose-graph mode and chordal initialisation: Jacobians vs central differences, the g2o reader on
// malformed input, and the standard benchmark graphs of ../shared/data/pgo reaching the published optima.
#include <doctest/doctest.h>

#include <Eigen/Eigenvalues>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <random>
#include <sstream>

#include "surecore/chordal_init.h"
#include "surecore/io/atomic_file.h"
#include "surecore/io/g2o_io.h"
#include "surecore/pose_graph.h"
#include "surecore/pose_graph_se3.h"
#include "tests/test_support.h"

using namespace sure::core;

namespace {

Eigen::Isometry3d random_pose(std::mt19937& rng, double t_scale = 1.0) {
  std::normal_distribution<double> n(0.0, 1.0);
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = so3_exp(Eigen::Vector3d(n(rng), n(rng), n(rng)));
  T.translation() = t_scale * Eigen::Vector3d(n(rng), n(rng), n(rng));
  return T;
}

const char* kTiny =
    "VERTEX_SE3:QUAT 0 0 0 0 0 0 0 1\n"
    "VERTEX_SE3:QUAT 1 1 0 0 0 0 0 1\n"
    "# a comment\n"
    "\n"
    "EDGE_SE3:QUAT 0 1 1 0 0 0 0 0 1 100 0 0 0 0 0 100 0 0 0 0 100 0 0 0 25 0 0 25 0 25\n";

}  // namespace

TEST_CASE("pgo se3: chordal residual Jacobians match central differences") {
  std::mt19937 rng(3);
  for (int trial = 0; trial < 5; ++trial) {
    const Eigen::Isometry3d Ti = random_pose(rng), Tj = random_pose(rng), Z = random_pose(rng);
    const double tau = 2.5, kappa = 0.7;
    ChordalJacobian Ji, Jj;
    ChordalEdgeResidual(Ti, Tj, Z, tau, kappa, &Ji, &Jj);
    const double h = 1e-6;
    for (int k = 0; k < 6; ++k) {
      const Vector6d d = Vector6d::Unit(k) * h;
      const ChordalResidual ni = (ChordalEdgeResidual(Se3Retract(Ti, d), Tj, Z, tau, kappa) -
                                  ChordalEdgeResidual(Se3Retract(Ti, -d), Tj, Z, tau, kappa)) /
                                 (2 * h);
      const ChordalResidual nj = (ChordalEdgeResidual(Ti, Se3Retract(Tj, d), Z, tau, kappa) -
                                  ChordalEdgeResidual(Ti, Se3Retract(Tj, -d), Z, tau, kappa)) /
                                 (2 * h);
      CAPTURE(k);
      CHECK((Ji.col(k) - ni).norm() < 1e-7);
      CHECK((Jj.col(k) - nj).norm() < 1e-7);
    }
  }
}

TEST_CASE("pgo se3: g2o reader accepts the format and names file and line for every malformed line") {
  G2oFile f;
  REQUIRE(ParseG2o(kTiny, "tiny.g2o", &f).ok());
  CHECK(f.graph.nodes.size() == 2);
  REQUIRE(f.graph.edges.size() == 1);
  CHECK(f.edge_line[0] == 5);
  CHECK(f.graph.edges[0].information(0, 0) == 100);
  CHECK(f.graph.edges[0].information(5, 5) == 25);
  CHECK(f.graph.fixed[0]);
  CHECK(!f.graph.fixed[1]);
  // The written form reads back to the same graph.
  G2oFile back;
  REQUIRE(ParseG2o(FormatG2o(f), "back.g2o", &back).ok());
  CHECK(back.graph.edges[0].i_T_j.isApprox(f.graph.edges[0].i_T_j));
  CHECK(back.graph.nodes[1].isApprox(f.graph.nodes[1]));

  const std::string v0 = "VERTEX_SE3:QUAT 0 0 0 0 0 0 0 1\n", v1 = "VERTEX_SE3:QUAT 1 1 0 0 0 0 0 1\n";
  const std::string info = " 1 0 0 0 0 0 1 0 0 0 0 1 0 0 0 1 0 0 1 0 1\n";
  struct Case {
    std::string text, expect;
  };
  const Case cases[] = {
      {v0 + "VERTEX_SE3:QUAT 1 1 0 0 0 0 0\n", "tiny.g2o:2: VERTEX_SE3:QUAT has 7 fields"},
      {v0 + "VERTEX_SE3:QUAT 1 1 0 0 0 0 0 1 7\n", "tiny.g2o:2: VERTEX_SE3:QUAT has 9 fields"},
      {v0 + "VERTEX_SE3:QUAT -1 1 0 0 0 0 0 1\n", "tiny.g2o:2: vertex id '-1'"},
      {v0 + "VERTEX_SE3:QUAT 1 1 0 nan 0 0 0 1\n", "tiny.g2o:2: vertex 1: 'nan' is not a finite number"},
      {v0 + "VERTEX_SE3:QUAT 1 1 0 1e999 0 0 0 1\n", "tiny.g2o:2: vertex 1: '1e999'"},
      {v0 + "VERTEX_SE3:QUAT 1 1 0 0x 0 0 0 1\n", "tiny.g2o:2: vertex 1: '0x'"},
      {v0 + "VERTEX_SE3:QUAT 1 1 0 0 0 0 0 0\n", "tiny.g2o:2: vertex 1: the quaternion"},
      {v0 + "VERTEX_SE3:QUAT 0 1 0 0 0 0 0 1\n", "tiny.g2o:2: vertex id 0 appears twice"},
      {v0 + "VERTEX_SE2 1 0 0 0\n", "tiny.g2o:2: unsupported element 'VERTEX_SE2'"},
      {v0 + v1 + "EDGE_SE3:QUAT 0 1 1 0 0 0 0 0 1" + info.substr(0, info.size() - 3) + "\n",
       "tiny.g2o:3: EDGE_SE3:QUAT has 29 fields"},
      {v0 + v1 + "EDGE_SE3:QUAT 0 0 1 0 0 0 0 0 1" + info, "tiny.g2o:3: edge from vertex 0 to itself"},
      {v0 + v1 + "EDGE_SE3:QUAT 0 7 1 0 0 0 0 0 1" + info, "tiny.g2o:3: edge to vertex 7, which the file"},
      {v0 + v1 + "EDGE_SE3:QUAT 0 1 1 0 0 0 0 0 1 inf" + info.substr(2),
       "tiny.g2o:3: information entry 'inf'"},
      {v0 + v1 + "EDGE_SE3:QUAT 0 1 1 0 0 0 0 0 0" + info, "tiny.g2o:3: edge measurement: the quaternion"},
      {v0 + "FIX 9\n", "tiny.g2o:2: FIX of vertex 9"},
      {v0 + "FIX\n", "tiny.g2o:2: FIX without a vertex id"},
      {"# only a comment\n", "tiny.g2o:1: no VERTEX_SE3:QUAT"},
      {"", "tiny.g2o:1: no VERTEX_SE3:QUAT"},
      {v0 + std::string("VERTEX_SE3:QUAT 1 1 0 0 0 0 0 1\0", 33) + "\n", "tiny.g2o:2: a NUL byte"},
  };
  for (const Case& c : cases) {
    CAPTURE(c.text);
    G2oFile g;
    const Status st = ParseG2o(c.text, "tiny.g2o", &g);
    REQUIRE(!st.ok());
    CHECK(st.message().rfind(c.expect, 0) == 0);
    CHECK(st.message().find('\n') == std::string::npos);
  }
}

TEST_CASE("pgo se3: g2o reader survives random mutations of a valid file (errors name a line)") {
  std::mt19937 rng(11);
  const std::string base = kTiny;
  const std::string junk = " \t\n#.-+eE0123456789nanifxVERTEX_SE3:QUAT";
  int accepted = 0, rejected = 0;
  for (int trial = 0; trial < 3000; ++trial) {
    std::string s = base;
    const int edits = 1 + static_cast<int>(rng() % 4);
    for (int k = 0; k < edits && !s.empty(); ++k) {
      const size_t p = rng() % s.size();
      switch (rng() % 4) {
        case 0:
          s.erase(p, 1 + rng() % 8);
          break;
        case 1:
          s.insert(p, 1, junk[rng() % junk.size()]);
          break;
        case 2:
          s[p] = static_cast<char>(rng() % 256);
          break;
        default:
          s = s.substr(0, p);
          break;
      }
    }
    G2oFile g;
    const Status st = ParseG2o(s, "m.g2o", &g);
    if (st.ok()) {
      ++accepted;
      for (const Se3Edge& e : g.graph.edges) {
        REQUIRE(e.i >= 0);
        REQUIRE(e.i < static_cast<int>(g.graph.nodes.size()));
        REQUIRE(e.j < static_cast<int>(g.graph.nodes.size()));
        REQUIRE(e.i != e.j);
        REQUIRE(e.information.allFinite());
      }
      for (const auto& T : g.graph.nodes) REQUIRE(T.matrix().allFinite());
    } else {
      ++rejected;
      REQUIRE(st.message().rfind("m.g2o:", 0) == 0);
    }
  }
  CHECK(rejected > 1000);
  CHECK(accepted > 0);
}

TEST_CASE("pgo se3: chordal initialisation recovers a consistent graph exactly (SE(3) and Sim(3))") {
  std::mt19937 rng(5);
  const int n = 30;
  std::vector<Sim3> truth(n);
  for (int k = 0; k < n; ++k) {
    truth[k] = Sim3(random_pose(rng, 2.0));
    truth[k].s = std::exp(0.2 * std::normal_distribution<double>(0, 1)(rng));
  }
  truth[0] = Sim3();
  std::vector<RelativeMotion> edges;
  for (int k = 1; k < n; ++k) edges.push_back({k - 1, k, truth[k - 1].inverse() * truth[k], 1, 1, 1});
  for (int k = 0; k + 7 < n; k += 3) edges.push_back({k, k + 7, truth[k].inverse() * truth[k + 7], 2, 3, 1});
  for (bool scale : {false, true}) {
    std::vector<Sim3> t = truth;
    if (!scale)
      for (Sim3& T : t) T.s = 1;
    std::vector<RelativeMotion> e = edges;
    for (RelativeMotion& m : e) m.i_T_j = t[m.i].inverse() * t[m.j];
    std::vector<Sim3> out(n);
    REQUIRE(ChordalInitialization(e, 0, scale, &out).ok());
    for (int k = 0; k < n; ++k) {
      CHECK((out[k].R - t[k].R).norm() < 1e-9);
      CHECK((out[k].t - t[k].t).norm() < 1e-9);
      CHECK(std::abs(out[k].s - t[k].s) < 1e-9);
    }
  }
  // A disconnected node is an error, not a silent guess.
  std::vector<Sim3> out(n + 1);
  CHECK(!ChordalInitialization(edges, 0, false, &out).ok());
}

namespace {

struct Benchmark {
  const char* name;
  double f_min;           // SE-Sync's F at the global optimum (../shared/data/pgo/README.md, "F min")
  double f_at_ceres;      // F at the Ceres optimum of the original objective ("F at Ceres opt")
  double f_at_ceres_tol;  // relative, from the printed digits
};

bool read_ceres_opt(const std::string& path, std::vector<Eigen::Isometry3d>* poses) {
  std::ifstream in(path);
  if (!in) return false;
  int id;
  double x, y, z, qx, qy, qz, qw;
  while (in >> id >> x >> y >> z >> qx >> qy >> qz >> qw) {
    if (id != static_cast<int>(poses->size())) return false;
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.linear() = Eigen::Quaterniond(qw, qx, qy, qz).normalized().toRotationMatrix();
    T.translation() = Eigen::Vector3d(x, y, z);
    poses->push_back(T);
  }
  return true;
}

}  // namespace

TEST_CASE("pgo se3: the standard benchmark graphs reach the published optimum from the chordal init") {
  if (!sure::test::have_shared("data/pgo/sphere2500.g2o")) return;
  const Benchmark benches[] = {{"tinyGrid3D", 18.519366, 18.519366, 1e-6},
                               {"smallGrid3D", 1025.3981, 1025.3981, 1e-6},
                               {"sphere2500", 1687.006, 1730.79, 1e-5},
                               {"parking-garage", 1.262524, 1.266077, 1e-6}};
  for (const Benchmark& b : benches) {
    CAPTURE(b.name);
    const std::string base = (sure::test::shared_dir() / "data/pgo" / b.name).string();
    G2oFile f;
    REQUIRE(ReadG2o(base + ".g2o", &f).ok());
    REQUIRE(ValidateSe3Graph(f.graph, Se3Objective::kChordal).ok());
    // Our F agrees with the README's value at the Ceres optimum (checks the objective's definition).
    std::vector<Eigen::Isometry3d> ceres;
    REQUIRE(read_ceres_opt(base + ".ceres-opt.txt", &ceres));
    REQUIRE(ceres.size() == f.graph.nodes.size());
    Se3Graph at_ceres = f.graph;
    at_ceres.nodes = ceres;
    const double f_ceres = ObjectiveValue(at_ceres, Se3Objective::kChordal);
    CHECK(std::abs(f_ceres - b.f_at_ceres) / b.f_at_ceres < b.f_at_ceres_tol);

    const auto t0 = std::chrono::steady_clock::now();
    REQUIRE(ChordalInitialization(&f.graph).ok());
    PgoConfig cfg;
    cfg.max_iterations = 100;
    cfg.function_tolerance = 1e-10;
    cfg.step_tolerance = 1e-10;
    cfg.reuse_factorization_below = 1e-4;  // chord steps near the optimum (block_lm.h)
    const PgoSummary sum = OptimizeSe3(&f.graph, Se3Objective::kChordal, cfg);
    const double sec = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    REQUIRE(sum.ok());
    const double rel = (sum.final_cost - b.f_min) / b.f_min;
    std::printf("pgo se3 %-15s F chordal init %.8g -> %.8g (F min %.8g, rel %+.2e), %d iterations, %.3f s\n",
                b.name, sum.initial_cost, sum.final_cost, b.f_min, rel, sum.iterations, sec);
    CHECK(std::abs(rel) < 1e-5);
    CHECK(sum.final_cost == doctest::Approx(ObjectiveValue(f.graph, Se3Objective::kChordal)).epsilon(1e-12));
  }
}

namespace {

// A loop-closure graph as the Corrector builds it: an odometry chain with scale drift and a rotation bias
// (isotropic information 1), loop edges with the true relative pose (information 1e4 / 1e2).
PoseGraph drifting_loop_graph(int n, int laps, double yaw_bias, double scale_drift,
                              std::vector<Sim3>* truth) {
  const int per_lap = n / laps;
  std::vector<Sim3> gt(n);
  for (int k = 0; k < n; ++k) {
    const double a = 2.0 * M_PI * (k % per_lap) / per_lap;
    gt[k] = Sim3(so3_exp(Eigen::Vector3d(0, -a, 0)),
                 Eigen::Vector3d(4 * std::cos(a), 0.1 * std::sin(3 * a), 4 * std::sin(a)));
  }
  PoseGraph g;
  g.AddNode(gt[0]);
  for (int k = 1; k < n; ++k) {
    Sim3 rel = gt[k - 1].inverse() * gt[k];
    rel.t *= std::pow(1.0 + scale_drift, k / 10.0);
    rel.R = rel.R * so3_exp(Eigen::Vector3d(0.1 * yaw_bias, yaw_bias, -0.3 * yaw_bias));
    g.AddNode(g.node(k - 1) * rel);
    g.AddEdge({k - 1, k, rel, IsotropicInformation(1.0)});
  }
  if (laps == 1) {
    g.AddEdge({n - 1, 2, gt[n - 1].inverse() * gt[2], IsotropicInformation(1e4)});
  } else {
    for (int k = per_lap; k < n; k += 25)
      g.AddEdge({k % per_lap, k, gt[k % per_lap].inverse() * gt[k], IsotropicInformation(1e2)});
  }
  *truth = gt;
  return g;
}

double sim3_aligned_rmse(const std::vector<Sim3>& est, const std::vector<Sim3>& gt) {
  Eigen::Matrix3Xd x(3, est.size()), y(3, gt.size());
  for (size_t k = 0; k < est.size(); ++k) x.col(k) = est[k].t, y.col(k) = gt[k].t;
  const Eigen::Matrix4d T = Eigen::umeyama(x, y, true);
  const Eigen::Matrix3Xd xa = (T.topLeftCorner<3, 3>() * x).colwise() + T.topRightCorner<3, 1>();
  return std::sqrt((xa - y).colwise().squaredNorm().mean());
}

}  // namespace

TEST_CASE("pgo: chordal initialisation on the Sim(3) loop-closure graph (numbers printed)") {
  struct Case {
    const char* name;
    int n, laps;
    double yaw_bias, scale_drift;
  };
  const Case cases[] = {{"1 lap, mild drift (test_pgo's graph)", 120, 1, 0.0015, 0.01},
                        {"1 lap, 0.6 rad rotation drift", 120, 1, 0.005, 0.01},
                        {"1 lap, 1.8 rad rotation drift", 120, 1, 0.015, 0.01},
                        {"4 laps of 250, 30 loops, 1.5 rad", 1000, 4, 0.0015, 0.005}};
  for (const Case& c : cases) {
    CAPTURE(c.name);
    std::vector<Sim3> gt;
    const PoseGraph base = drifting_loop_graph(c.n, c.laps, c.yaw_bias, c.scale_drift, &gt);
    double cost[2], rmse[2], ms[2];
    int iters[2];
    for (int chordal = 0; chordal < 2; ++chordal) {
      PoseGraph g = base;
      const auto t0 = std::chrono::steady_clock::now();
      if (chordal) REQUIRE(ChordalInitialization(&g).ok());
      const PgoSummary s = g.Optimize(PgoConfig{});
      ms[chordal] = 1e3 * std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      REQUIRE(s.ok());
      cost[chordal] = s.final_cost;
      iters[chordal] = s.iterations;
      rmse[chordal] = sim3_aligned_rmse(g.nodes(), gt);
    }
    std::printf(
        "sim3 pgo %-36s from odometry: cost %.4g, %2d its, ATE %.4f m, %.1f ms | chordal init: cost "
        "%.4g, %2d its, ATE %.4f m, %.1f ms\n",
        c.name, cost[0], iters[0], rmse[0], ms[0], cost[1], iters[1], rmse[1], ms[1]);
    CHECK(cost[1] <= cost[0] * (1 + 1e-6) + 1e-9);
  }
}

TEST_CASE("pgo se3: exact Hessian of a chordal term (JᵀJ + curvature) matches central differences") {
  std::mt19937 rng(9);
  for (int trial = 0; trial < 4; ++trial) {
    const Eigen::Isometry3d Ti = random_pose(rng), Tj = random_pose(rng), Z = random_pose(rng);
    const double tau = 1.7, kappa = 0.9;
    // f(δ_i, δ_j) = ½‖r‖²; its Hessian at 0 is JᵀJ + S.
    auto f = [&](const Vector6d& di, const Vector6d& dj) {
      return 0.5 * ChordalEdgeResidual(Se3Retract(Ti, di), Se3Retract(Tj, dj), Z, tau, kappa).squaredNorm();
    };
    ChordalJacobian Ji, Jj;
    const ChordalResidual r = ChordalEdgeResidual(Ti, Tj, Z, tau, kappa, &Ji, &Jj);
    Eigen::Matrix3d Si, Sj;
    ChordalEdgeCurvature(Ti, Tj, Z, tau, kappa, r, &Si, &Sj);
    Eigen::Matrix<double, 12, 12> H, Jfull;
    Jfull << Ji, Jj;
    H = Jfull.transpose() * Jfull;
    H.block<3, 3>(3, 3) += Si;
    H.block<3, 3>(9, 9) += Sj;
    const double h = 1e-4;
    Eigen::Matrix<double, 12, 12> Hn;
    for (int a = 0; a < 12; ++a)
      for (int b = 0; b < 12; ++b) {
        auto at = [&](double sa, double sb) {
          Eigen::Matrix<double, 12, 1> d = Eigen::Matrix<double, 12, 1>::Zero();
          d[a] += sa * h;
          d[b] += sb * h;
          return f(d.head<6>(), d.tail<6>());
        };
        Hn(a, b) = (at(1, 1) - at(1, -1) - at(-1, 1) + at(-1, -1)) / (4 * h * h);
      }
    CHECK((H - Hn).norm() < 1e-5 * (1 + H.norm()));
  }
}

TEST_CASE("pgo se3: information that is not positive definite is projected to the nearest PSD matrix") {
  std::mt19937 rng(21);
  std::normal_distribution<double> n(0.0, 1.0);
  Se3Graph g;
  g.nodes.assign(4, Eigen::Isometry3d::Identity());
  for (int e = 0; e < 3; ++e) {
    Se3Edge ed;
    ed.i = e, ed.j = e + 1;
    ed.i_T_j.translation() = Eigen::Vector3d(1, 0.2, 0);
    Matrix6d A;
    for (int r = 0; r < 6; ++r)
      for (int c = 0; c < 6; ++c) A(r, c) = n(rng);
    ed.information =
        e == 1 ? Matrix6d(A * A.transpose() + Matrix6d::Identity()) : Matrix6d(A + A.transpose());
    g.edges.push_back(ed);
  }
  const Se3Graph before = g;
  CHECK(!ValidateSe3Graph(g, Se3Objective::kG2o).ok());
  const std::vector<NonPositiveInformation> bad = ProjectInformationToPsd(&g);
  REQUIRE(bad.size() == 2);  // edges 0 and 2 (random symmetric: indefinite); edge 1 is positive definite
  CHECK(bad[0].edge == 0);
  CHECK(bad[1].edge == 2);
  CHECK(g.edges[1].information == before.edges[1].information);
  CHECK(ValidateSe3Graph(g, Se3Objective::kG2o).ok());
  for (const NonPositiveInformation& b : bad) {
    const Matrix6d& A = before.edges[b.edge].information;
    const Matrix6d& P = g.edges[b.edge].information;
    const Eigen::SelfAdjointEigenSolver<Matrix6d> ea(A), ep(P);
    CHECK(b.min_eigenvalue == doctest::Approx(ea.eigenvalues()(0)));
    CHECK(ep.eigenvalues()(0) > -1e-12 * P.norm());
    // A − P is the negative part of A: negative semidefinite, and P keeps A's positive eigenvalues.
    const double max_eig_of_difference = Eigen::SelfAdjointEigenSolver<Matrix6d>(A - P).eigenvalues()(5);
    CHECK(max_eig_of_difference < 1e-12 * A.norm());
    for (int k = 0; k < 6; ++k)
      CHECK(ep.eigenvalues()(k) ==
            doctest::Approx(std::max(ea.eigenvalues()(k), 0.0)).epsilon(1e-9).scale(1));
    // Nearest in the Frobenius norm: no closer PSD matrix among random PSD perturbations of P.
    for (int t = 0; t < 50; ++t) {
      Matrix6d B;
      for (int r = 0; r < 6; ++r)
        for (int c = 0; c < 6; ++c) B(r, c) = 0.1 * n(rng);
      const Matrix6d Q = P + B * B.transpose();
      CHECK((A - Q).norm() >= (A - P).norm() - 1e-12);
    }
  }
  // The g2o objective on the projected graph is bounded below and the optimiser runs.
  PgoConfig cfg;
  cfg.max_iterations = 50;
  const PgoSummary s = OptimizeSe3(&g, Se3Objective::kG2o, cfg);
  CHECK(s.ok());
  CHECK(s.final_cost > -1e-12);  // bounded below (round-off of the projected matrices aside)
}
