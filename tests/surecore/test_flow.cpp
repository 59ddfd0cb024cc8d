// Induced flow (Eq. 1): exactness on a synthetic room, Jacobians against central differences, overlap stats.
#include <doctest/doctest.h>

#include <cmath>
#include <limits>

#include "surecore/induced_flow.h"
#include "surecore/translation_gn.h"
#include "tests/surecore/synthetic_room.h"

using namespace sure::core;
using sure::test::MakePose;
using sure::test::Room;

namespace {
const Pinhole kK{100.0, 100.0, 79.5, 59.5};
constexpr int kW = 160, kH = 120;
}  // namespace

TEST_CASE("induced flow is exact for exact depth and pose") {
  const Room room;
  const Eigen::Isometry3d world_T_prev = MakePose({0.02, -0.05, 0.01}, {0.1, 0.0, 0.2});
  const Eigen::Isometry3d world_T_cur = MakePose({-0.03, 0.08, 0.02}, {0.25, -0.1, 0.35});
  const Eigen::Isometry3d prev_T_cur = world_T_prev.inverse() * world_T_cur;
  int checked = 0;
  for (int y = 3; y < kH; y += 7) {
    for (int x = 2; x < kW; x += 9) {
      const double d = room.RayDepth(world_T_cur, kK, x, y);
      Eigen::Vector2d f;
      REQUIRE(InducedFlow(kK, kK, prev_T_cur, x, y, d, &f));
      // The same world point seen from prev: its depth along the ray through u + f must equal the point's z.
      const Eigen::Vector3d p_prev = prev_T_cur * kK.Unproject(x, y, d);
      const double d_prev = room.RayDepth(world_T_prev, kK, x + f.x(), y + f.y());
      CAPTURE(x);
      CAPTURE(y);
      CHECK(std::abs(d_prev - p_prev.z()) < 1e-9);
      ++checked;
    }
  }
  CHECK(checked > 200);
}

TEST_CASE("induced flow Jacobians match central differences") {
  const Eigen::Isometry3d prev_T_cur = MakePose({0.05, -0.02, 0.1}, {0.3, -0.1, 0.2});
  const double u = 37.25, v = 81.5, d = 2.7, h = 1e-6, tol = 1e-5;  // tol: relative to the entry size ~1e2
  Eigen::Vector2d f;
  Eigen::Matrix<double, 2, 3> J_t;
  Eigen::Vector2d J_d;
  REQUIRE(InducedFlow(kK, kK, prev_T_cur, u, v, d, &f, &J_t, &J_d));
  for (int k = 0; k < 3; ++k) {
    Eigen::Isometry3d Tp = prev_T_cur, Tm = prev_T_cur;
    Tp.translation()[k] += h;
    Tm.translation()[k] -= h;
    Eigen::Vector2d fp, fm;
    REQUIRE(InducedFlow(kK, kK, Tp, u, v, d, &fp));
    REQUIRE(InducedFlow(kK, kK, Tm, u, v, d, &fm));
    CHECK(((fp - fm) / (2 * h) - J_t.col(k)).norm() < tol * 100);
  }
  Eigen::Vector2d fp, fm;
  REQUIRE(InducedFlow(kK, kK, prev_T_cur, u, v, d + h, &fp));
  REQUIRE(InducedFlow(kK, kK, prev_T_cur, u, v, d - h, &fm));
  CHECK(((fp - fm) / (2 * h) - J_d).norm() < tol * 100);
}

TEST_CASE("point-to-plane residual Jacobians match central differences") {
  const Eigen::Matrix3d R = MakePose({0.1, 0.2, -0.3}, Eigen::Vector3d::Zero()).linear();
  const Eigen::Vector3d t(0.1, -0.2, 0.05), n = Eigen::Vector3d(0.3, -0.4, 0.8).normalized(),
                                            Q(0.2, 0.1, 2.5);
  const double u = 50.3, v = 20.7, D = 2.2, h = 1e-5, tol = 1e-8;
  auto residual = [&](double uu, double vv, const Eigen::Vector3d& tt) {
    return PointToPlaneResidual(n, R * kK.Unproject(uu, vv, D) + tt, Q);
  };
  Eigen::RowVector3d d_r_d_t;
  PointToPlaneResidual(n, R * kK.Unproject(u, v, D) + t, Q, &d_r_d_t);
  for (int k = 0; k < 3; ++k) {
    Eigen::Vector3d tp = t, tm = t;
    tp[k] += h;
    tm[k] -= h;
    CHECK(std::abs((residual(u, v, tp) - residual(u, v, tm)) / (2 * h) - d_r_d_t[k]) < tol);
  }
  // (c_u, c_v) of the variance propagation are d r / d(u, v) at fixed depth.
  const Eigen::Vector2d c = ResidualPixelJacobian(n, R, D, kK);
  CHECK(std::abs((residual(u + h, v, t) - residual(u - h, v, t)) / (2 * h) - c.x()) < tol);
  CHECK(std::abs((residual(u, v + h, t) - residual(u, v - h, t)) / (2 * h) - c.y()) < tol);
}

TEST_CASE("mean induced flow and overlap") {
  const Room room;
  const Eigen::Isometry3d world_T_ref = MakePose({0, 0, 0}, {0, 0, 0});
  const auto depth = room.Render(world_T_ref, kK, kW, kH);
  const DepthMap view = sure::test::View(depth, kW, kH);
  SUBCASE("identical frames: zero flow, full overlap") {
    const FlowStats s = MeanInducedFlow(view, kK, kK, kW, kH, Eigen::Isometry3d::Identity(), 4, 0.1, 80, 16);
    REQUIRE(s.ok);
    CHECK(s.samples == (kW / 4) * (kH / 4));
    CHECK(s.mean_flow < 1e-9);
    CHECK(s.overlap == 1.0);
  }
  SUBCASE("a pure sideways shift of the reference moves every pixel by fx·b/z") {
    // Translate by b along x and compare the mean flow with the mean of fx·b/z over the valid samples.
    const double b = 0.05;
    const Eigen::Isometry3d ref_T_cur = MakePose({0, 0, 0}, {b, 0, 0});
    const FlowStats s = MeanInducedFlow(view, kK, kK, kW, kH, ref_T_cur, 4, 0.1, 80, 16);
    REQUIRE(s.ok);
    double sum = 0;
    int n = 0;
    for (int y = 2; y < kH; y += 4)
      for (int x = 2; x < kW; x += 4) {
        const double z = depth[y * kW + x];
        const double u2 = x + kK.fx * b / z;
        if (u2 <= kW - 1) {
          sum += kK.fx * b / z;
          ++n;
        }
      }
    CHECK(s.valid == n);
    CHECK(std::abs(s.mean_flow - sum / n) < 1e-6);
    CHECK(s.overlap < 1.0);
  }
  SUBCASE("degenerate: no valid depth") {
    std::vector<float> bad(kW * kH, std::numeric_limits<float>::quiet_NaN());
    for (int i = 0; i < kW * kH; i += 2) bad[i] = 0.0f;
    const FlowStats s = MeanInducedFlow(sure::test::View(bad, kW, kH), kK, kK, kW, kH,
                                        Eigen::Isometry3d::Identity(), 4, 0.1, 80, 16);
    CHECK_FALSE(s.ok);
    CHECK(s.samples == 0);
    CHECK(std::string(s.reason).size() > 0);
  }
}
