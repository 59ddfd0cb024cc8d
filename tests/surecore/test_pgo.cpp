// Sim(3) pose-graph optimisation: edge Jacobians vs central differences, no-op on a consistent chain, closing
// a synthetic loop with injected scale and rotation drift, warm-started online use, bad input.
#include <doctest/doctest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <random>

#include "surecore/pose_graph.h"

using namespace sure::core;

namespace {

constexpr double kJacobianTol = 1e-7;  // central differences, h = 1e-6

std::vector<Sim3> circle_trajectory(int n, double radius) {
  std::vector<Sim3> T(n);
  for (int k = 0; k < n; ++k) {
    const double a = 2.0 * M_PI * k / n;
    // Camera looks along the tangent (z forward), y down: rotation about world y.
    T[k] = Sim3(so3_exp(Eigen::Vector3d(0, -a, 0)),
                Eigen::Vector3d(radius * std::cos(a), 0.1 * std::sin(3 * a), radius * std::sin(a)));
  }
  return T;
}

double position_rmse(const std::vector<Sim3>& a, const std::vector<Sim3>& b) {
  double s = 0;
  for (size_t k = 0; k < a.size(); ++k) s += (a[k].t - b[k].t).squaredNorm();
  return std::sqrt(s / a.size());
}

// ATE after a Sim(3) alignment of positions (Eigen::umeyama, independent of surecore's evaluation code): a
// loop fixes the shape of a scale-drifting trajectory, not its global scale, which only the alignment
// absorbs.
double aligned_rmse(const std::vector<Sim3>& est, const std::vector<Sim3>& gt) {
  Eigen::Matrix3Xd x(3, est.size()), y(3, gt.size());
  for (size_t k = 0; k < est.size(); ++k) x.col(k) = est[k].t, y.col(k) = gt[k].t;
  const Eigen::Matrix4d T = Eigen::umeyama(x, y, true);
  const Eigen::Matrix3Xd xa = (T.topLeftCorner<3, 3>() * x).colwise() + T.topRightCorner<3, 1>();
  return std::sqrt((xa - y).colwise().squaredNorm().mean());
}

}  // namespace

TEST_CASE("pgo: edge residual Jacobians match central differences of right perturbations") {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-1, 1);
  auto rv = [&](double s) {
    Vector7d v;
    for (int k = 0; k < 7; ++k) v[k] = s * u(rng);
    return v;
  };
  for (double noise : {0.0, 0.05, 0.4}) {
    CAPTURE(noise);
    const Sim3 Ti = sim3_exp(rv(1.0)), Tj = sim3_exp(rv(1.0));
    const Sim3 Z = Ti.inverse() * Tj * sim3_exp(rv(noise));
    Matrix7d Ji, Jj;
    EdgeResidual(Ti, Tj, Z, &Ji, &Jj);
    Matrix7d Ni, Nj;
    const double h = 1e-6;
    for (int k = 0; k < 7; ++k) {
      Vector7d d = Vector7d::Zero();
      d[k] = h;
      Ni.col(k) = (EdgeResidual(Ti * sim3_exp(d), Tj, Z) - EdgeResidual(Ti * sim3_exp(-d), Tj, Z)) / (2 * h);
      Nj.col(k) = (EdgeResidual(Ti, Tj * sim3_exp(d), Z) - EdgeResidual(Ti, Tj * sim3_exp(-d), Z)) / (2 * h);
    }
    CHECK((Ji - Ni).norm() < kJacobianTol);
    CHECK((Jj - Nj).norm() < kJacobianTol);
  }
}

TEST_CASE("pgo: a consistent chain (with a consistent loop) is a no-op") {
  const std::vector<Sim3> gt = circle_trajectory(50, 3.0);
  PoseGraph g;
  for (const Sim3& T : gt) g.AddNode(T);
  for (int k = 1; k < 50; ++k) g.AddEdgeFromCurrent(k - 1, k, IsotropicInformation(1.0));
  g.AddEdgeFromCurrent(49, 0, IsotropicInformation(100.0));
  const PgoSummary s = g.Optimize(PgoConfig{});
  CHECK(s.status == PgoStatus::kConverged);
  CHECK(s.initial_cost < 1e-20);
  CHECK(s.iterations <= 1);
  CHECK(position_rmse(g.nodes(), gt) < 1e-12);
}

TEST_CASE("pgo: closes a synthetic loop with scale and rotation drift") {
  const int n = 120;
  const std::vector<Sim3> gt = circle_trajectory(n, 4.0);
  // Odometry: true relative motion with a per-edge scale drift of 1 % and a small rotation bias.
  std::vector<Sim3> odo(n);
  odo[0] = gt[0];
  PoseGraph g;
  g.AddNode(gt[0]);
  for (int k = 1; k < n; ++k) {
    Sim3 rel = gt[k - 1].inverse() * gt[k];
    rel.t *= std::pow(1.01, k / 10.0);
    rel.R = rel.R * so3_exp(Eigen::Vector3d(0.001, 0.0015, -0.0005));
    odo[k] = odo[k - 1] * rel;
    g.AddNode(odo[k]);
    g.AddEdge({k - 1, k, rel, IsotropicInformation(1.0)});
  }
  const double rmse_before = aligned_rmse(odo, gt);
  // Loop: the true relative pose between the last frame and frame 2, strongly weighted.
  g.AddEdge({n - 1, 2, gt[n - 1].inverse() * gt[2], IsotropicInformation(1e4)});
  const PgoSummary s = g.Optimize(PgoConfig{});
  MESSAGE(std::string(ToString(s.status)), " its=", s.iterations, " cost ", s.initial_cost, " -> ",
          s.final_cost, " rmse ", rmse_before, " -> ", aligned_rmse(g.nodes(), gt));
  CHECK(s.ok());
  CHECK(s.final_cost < 1e-2 * s.initial_cost);
  // The loop residual is closed.
  CHECK(EdgeResidual(g.node(n - 1), g.node(2), gt[n - 1].inverse() * gt[2]).norm() < 1e-3);
  CHECK(aligned_rmse(g.nodes(), gt) < rmse_before / 3.0);  // at least a factor 3 (measured 3.5)
  CHECK(g.node(0).t == gt[0].t);                           // gauge fixed
}

TEST_CASE("pgo: online use, warm-started after each loop") {
  const int n = 200;
  const std::vector<Sim3> gt = circle_trajectory(100, 3.0);
  PoseGraph g;
  g.AddNode(gt[0]);
  Sim3 chain = gt[0];
  int loops = 0;
  for (int k = 1; k < n; ++k) {
    Sim3 rel = gt[(k - 1) % 100].inverse() * gt[k % 100];
    rel.t *= 1.02;
    chain = g.node(k - 1) * rel;  // the runner chains from the latest optimised pose
    g.AddNode(chain);
    g.AddEdge({k - 1, k, rel, IsotropicInformation(1.0)});
    if (k % 100 == 99 || k == 150) {  // revisits
      const int j = k % 100 == 99 ? 1 : 50;
      g.AddEdge({k, j, gt[k % 100].inverse() * gt[j], IsotropicInformation(1e3)});
      const PgoSummary s = g.Optimize(PgoConfig{});
      CHECK(s.ok());
      CHECK(s.final_cost < s.initial_cost);
      ++loops;
    }
  }
  CHECK(loops == 3);
  for (int k = 0; k < n; ++k) CHECK(g.node(k).R.allFinite());
}

TEST_CASE("pgo: bad input leaves the poses unchanged and says why") {
  PoseGraph g;
  g.AddNode(Sim3());
  g.AddNode(Sim3(Eigen::Matrix3d::Identity(), Eigen::Vector3d(1, 0, 0)));
  g.AddEdge({0, 5, Sim3(), IsotropicInformation(1.0)});
  PgoSummary s = g.Optimize(PgoConfig{});
  CHECK(s.status == PgoStatus::kBadInput);
  CHECK(s.message.find("edge 0") != std::string::npos);
  PoseGraph h;
  h.AddNode(Sim3());
  h.AddNode(Sim3());
  Sim3 bad;
  bad.t.x() = std::nan("");
  h.AddEdge({0, 1, bad, IsotropicInformation(1.0)});
  s = h.Optimize(PgoConfig{});
  CHECK(s.status == PgoStatus::kBadInput);
  CHECK(h.node(1).t.allFinite());
  PoseGraph empty;
  empty.AddNode(Sim3());
  CHECK(empty.Optimize(PgoConfig{}).status == PgoStatus::kNoFreeNodes);
}

TEST_CASE("pgo: 1000 frames with loops (timing printed, not asserted on a shared machine)") {
  const int n = 1000;
  const std::vector<Sim3> gt = circle_trajectory(250, 5.0);
  PoseGraph g;
  g.AddNode(gt[0]);
  std::mt19937 rng(3);
  std::normal_distribution<double> nd(0, 1);
  for (int k = 1; k < n; ++k) {
    Sim3 rel = gt[(k - 1) % 250].inverse() * gt[k % 250];
    rel.t *= 1.005;
    rel.R = rel.R * so3_exp(Eigen::Vector3d(nd(rng), nd(rng), nd(rng)) * 1e-3);
    g.AddNode(g.node(k - 1) * rel);
    g.AddEdge({k - 1, k, rel, IsotropicInformation(1.0)});
  }
  for (int k = 250; k < n; k += 25)
    g.AddEdge({k, k % 250, gt[k % 250].inverse() * gt[k % 250], IsotropicInformation(1e2)});
  const std::clock_t c0 = std::clock();  // process CPU time: less distorted by other jobs than wall time
  const PgoSummary s = g.Optimize(PgoConfig{});
  const double ms = 1e3 * double(std::clock() - c0) / CLOCKS_PER_SEC;
  std::printf("pgo 1000 frames, %zu edges: %s, %d iterations, cost %.4g -> %.4g, %.1f ms CPU\n",
              g.edges().size(), ToString(s.status), s.iterations, s.initial_cost, s.final_cost, ms);
  CHECK(s.ok());
  CHECK(s.final_cost < 0.1 * s.initial_cost);
}
