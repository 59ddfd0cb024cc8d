// Point-to-plane ICP between two depth maps: recovers a known motion in a synthetic room (exact and noisy
// depth, with outliers), is the identity on identical frames, and reports failure on empty input.
#include <doctest/doctest.h>

#include <random>

#include "surecore/icp.h"
#include "surecore/lie.h"
#include "tests/surecore/synthetic_room.h"

using namespace sure::core;
using sure::test::MakePose;
using sure::test::Room;
using sure::test::View;

namespace {

constexpr int kW = 160, kH = 120;
const Pinhole kK{130.0, 130.0, 80.0, 60.0};

double rot_err(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b) {
  return so3_log(a.linear().transpose() * b.linear()).norm();
}

}  // namespace

TEST_CASE("icp: recovers a known relative motion between two rendered depth maps") {
  const Room room;
  const Eigen::Isometry3d world_T_tgt = MakePose({0.35, 0.3, 0.0}, {0.2, -0.3, 0.5});  // sees floor and walls
  struct Case {
    Eigen::Vector3d w, t;
    double noise, outliers;
  } cases[] = {{{0.0, 0.05, 0.02}, {0.10, -0.05, 0.08}, 0.0, 0.0},
               {{0.04, -0.06, 0.03}, {-0.15, 0.05, 0.20}, 0.003, 0.0},
               {{-0.03, 0.08, 0.0}, {0.12, 0.08, -0.1}, 0.003, 0.05}};
  for (const Case& c : cases) {
    CAPTURE(c.noise);
    CAPTURE(c.outliers);
    const Eigen::Isometry3d tgt_T_src = MakePose(c.w, c.t);
    std::vector<float> dt = room.Render(world_T_tgt, kK, kW, kH),
                       ds = room.Render(world_T_tgt * tgt_T_src, kK, kW, kH);
    std::mt19937 rng(11);
    std::normal_distribution<float> nd(0.f, 1.f);
    std::uniform_real_distribution<float> u(0.f, 1.f);
    for (auto* d : {&dt, &ds})
      for (float& z : *d) {
        z *= 1.0f + float(c.noise) * nd(rng);
        if (u(rng) < c.outliers) z = 0.5f + 3.0f * u(rng);  // random wrong depth
      }
    IcpConfig cfg;
    const IcpResult r =
        PointToPlaneIcp(View(ds, kW, kH), kK, View(dt, kW, kH), kK, Eigen::Isometry3d::Identity(), cfg);
    MESSAGE("icp: inliers ", r.inliers, "/", r.valid_source, " rmse ", r.rmse, " its ", r.iterations,
            " t err ", (r.target_T_source.translation() - tgt_T_src.translation()).norm(), " r err ",
            rot_err(r.target_T_source, tgt_T_src), " minEig ", r.min_eigenvalue, " dt ",
            (r.target_T_source.translation() - tgt_T_src.translation()).transpose());
    REQUIRE(r.converged);
    const double t_tol = c.noise == 0 ? 1e-4 : 0.01;   // [m]: exact depth vs 0.3 % depth noise
    const double r_tol = c.noise == 0 ? 1e-4 : 0.005;  // [rad]
    CHECK((r.target_T_source.translation() - tgt_T_src.translation()).norm() < t_tol);
    CHECK(rot_err(r.target_T_source, tgt_T_src) < r_tol);
    CHECK(r.inlier_ratio > (c.outliers > 0 ? 0.3 : 0.5));
    CHECK(r.min_eigenvalue > 1e-3);
  }
}

TEST_CASE("icp: a view of a single wall is flagged as degenerate (tiny smallest eigenvalue)") {
  const Room room;
  const Pinhole narrow{400.0, 400.0, 80.0, 60.0};  // ~22° field of view: only the far wall
  const Eigen::Isometry3d world_T_tgt = MakePose({0, 0, 0}, {0, 0, 0});
  const std::vector<float> dt = room.Render(world_T_tgt, narrow, kW, kH);
  const std::vector<float> ds = room.Render(MakePose({0, 0, 0}, {0.05, 0.0, 0.1}), narrow, kW, kH);
  const IcpResult r = PointToPlaneIcp(View(ds, kW, kH), narrow, View(dt, kW, kH), narrow,
                                      Eigen::Isometry3d::Identity(), IcpConfig{});
  CHECK(r.min_eigenvalue < 1e-6);
  CHECK(std::abs(r.target_T_source.translation().z() - 0.1) <
        1e-3);  // the wall's normal direction is observed
}

TEST_CASE("icp: identical frames give the identity; empty input is reported") {
  const Room room;
  const std::vector<float> d = room.Render(MakePose({0.1, -0.2, 0.05}, {0.3, 0.2, 1.0}), kK, kW, kH);
  const IcpResult r =
      PointToPlaneIcp(View(d, kW, kH), kK, View(d, kW, kH), kK, Eigen::Isometry3d::Identity(), IcpConfig{});
  REQUIRE(r.converged);
  CHECK(r.target_T_source.translation().norm() < 1e-6);
  CHECK(rot_err(r.target_T_source, Eigen::Isometry3d::Identity()) < 1e-6);
  CHECK(r.rmse < 1e-5);
  const IcpResult e =
      PointToPlaneIcp(DepthMap{}, kK, View(d, kW, kH), kK, Eigen::Isometry3d::Identity(), IcpConfig{});
  CHECK(!e.converged);
  CHECK(e.message == "empty depth map");
  std::vector<float> nan(d.size(), std::nanf(""));
  const IcpResult n =
      PointToPlaneIcp(View(nan, kW, kH), kK, View(d, kW, kH), kK, Eigen::Isometry3d::Identity(), IcpConfig{});
  CHECK(!n.converged);
  CHECK(n.target_T_source.matrix().allFinite());
}
