// Translation Gauss–Newton (Eqs. 5–8) on a synthetic room where the truth is known exactly.
#include <doctest/doctest.h>

#include <cmath>
#include <limits>
#include <random>

#include "surecore/translation_gn.h"
#include "tests/surecore/synthetic_room.h"

using namespace sure::core;
using sure::test::MakePose;
using sure::test::Room;
using sure::test::View;

namespace {
const Pinhole kK{100.0, 100.0, 79.5, 59.5};
constexpr int kW = 160, kH = 120;

struct Pair {
  Eigen::Isometry3d prev_T_cur;
  std::vector<float> cur, prev;
};
Pair MakePair() {
  const Room room;
  // Looking into a corner of the room, so every visible plane is oblique: a pixel shift then always moves the
  // residual, and σ_flow (a pixel-displacement uncertainty) can down-weight any pixel.
  const Eigen::Isometry3d world_T_prev = MakePose({-0.33, 0.45, 0.02}, {0.1, 0.0, 0.2});
  const Eigen::Isometry3d world_T_cur = MakePose({-0.31, 0.47, 0.03}, {0.16, -0.03, 0.27});
  return {world_T_prev.inverse() * world_T_cur, room.Render(world_T_cur, kK, kW, kH),
          room.Render(world_T_prev, kK, kW, kH)};
}
}  // namespace

TEST_CASE("GN recovers an injected translation error with the rotation fixed") {
  const Pair p = MakePair();
  const Eigen::Vector3d t_true = p.prev_T_cur.translation();
  Eigen::Isometry3d noisy = p.prev_T_cur;
  noisy.translation() += Eigen::Vector3d(0.02, -0.012, 0.015);  // 2.8 cm error on a 9.6 cm motion
  GaussNewtonConfig cfg;
  GNWorkspace ws;
  const GNSummary s =
      SolveTranslationGN(View(p.cur, kW, kH), {}, kK, View(p.prev, kW, kH), kK, noisy, cfg, &ws);
  REQUIRE(s.accepted());
  CHECK(s.iterations == 3);
  CHECK(s.valid_first > kW * kH / 2);
  CHECK(s.wrmse_last < s.wrmse_first);
  const double err_before = (noisy.translation() - t_true).norm();
  const double err_after = (s.t_gn - t_true).norm();
  CAPTURE(err_before);
  CAPTURE(err_after);
  CHECK(err_after < 1e-3);  // 1 mm: bilinear interpolation across plane edges is the only model error
  // Fusion (Eq. 12) moves μ of the way, with s_edge applied to the raw term only.
  const Eigen::Vector3d fused = FuseTranslation(s, 1.0, cfg.mu());
  CHECK((fused - ((1 - cfg.mu()) * noisy.translation() + cfg.mu() * s.t_gn)).norm() < 1e-15);
  CHECK((FuseTranslation(s, 1.5, 0.0) - 1.5 * noisy.translation()).norm() < 1e-15);
}

TEST_CASE("GN ignores outlier pixels when they are marked uncertain") {
  const Pair p = MakePair();
  const Eigen::Vector3d t_true = p.prev_T_cur.translation();
  Eigen::Isometry3d noisy = p.prev_T_cur;
  noisy.translation() += Eigen::Vector3d(0.01, 0.01, -0.01);
  // Corrupt the left 45 % of the source image with a +4 % depth bias (a smooth, plausible-looking error that
  // a distance gate cannot separate), and mark exactly those pixels as uncertain (σ = 30 px vs 1 px).
  std::vector<float> cur = p.cur, su(kW * kH, 0.0f), sv(kW * kH, 0.0f);
  const float big = static_cast<float>(std::log(30.0 * 30.0));
  for (int y = 0; y < kH; ++y)
    for (int x = 0; x < kW * 45 / 100; ++x) {
      cur[y * kW + x] *= 1.04f;
      su[y * kW + x] = sv[y * kW + x] = big;
    }
  GaussNewtonConfig cfg;
  GNWorkspace ws;
  const GNSummary unit =
      SolveTranslationGN(View(cur, kW, kH), {}, kK, View(p.prev, kW, kH), kK, noisy, cfg, &ws);
  const GNSummary weighted = SolveTranslationGN(View(cur, kW, kH), {su.data(), sv.data(), kW}, kK,
                                                View(p.prev, kW, kH), kK, noisy, cfg, &ws);
  REQUIRE(weighted.accepted());
  const double err_unit = (unit.t_gn - t_true).norm();
  const double err_weighted = (weighted.t_gn - t_true).norm();
  CAPTURE(err_unit);
  CAPTURE(err_weighted);
  const double err_before = (noisy.translation() - t_true).norm();  // 1.7 cm
  // Weighted: most of the injected error removed in the 3 iterations despite 45 % biased pixels; unit weights
  // are dragged far off by the bias (≈ 12 cm along the ray at 3 m).
  CHECK(err_weighted < 0.3 * err_before);
  CHECK(err_weighted < 0.1 * err_unit);
  // The weighted Hessian differs from the unit one, so the optional check (threshold 0.1) reports it.
  CHECK(weighted.hessian_rel > 0.1);
  GaussNewtonConfig checked = cfg;
  checked.hessian_check = true;
  const GNSummary h = SolveTranslationGN(View(cur, kW, kH), {su.data(), sv.data(), kW}, kK,
                                         View(p.prev, kW, kH), kK, noisy, checked, &ws);
  CHECK(h.status == GNStatus::kRejectedHessian);
  CHECK(h.t_gn == noisy.translation());
}

TEST_CASE("GN on degenerate input leaves the translation unchanged and says why") {
  const Pair p = MakePair();
  GaussNewtonConfig cfg;
  GNWorkspace ws;
  const Eigen::Vector3d t_raw = p.prev_T_cur.translation();
  SUBCASE("NaN and zero depth everywhere") {
    std::vector<float> bad(kW * kH, std::numeric_limits<float>::quiet_NaN());
    for (int i = 0; i < kW * kH; i += 3) bad[i] = 0.0f;
    const GNSummary s =
        SolveTranslationGN(View(bad, kW, kH), {}, kK, View(p.prev, kW, kH), kK, p.prev_T_cur, cfg, &ws);
    CHECK(s.status == GNStatus::kNoValidPixels);
    CHECK(s.t_gn == t_raw);
    CHECK(std::string(s.reason).size() > 0);
    const GNSummary s2 =
        SolveTranslationGN(View(p.cur, kW, kH), {}, kK, View(bad, kW, kH), kK, p.prev_T_cur, cfg, &ws);
    CHECK(s2.status == GNStatus::kNoValidPixels);
    CHECK(s2.t_gn == t_raw);
  }
  SUBCASE("empty map") {
    const GNSummary s = SolveTranslationGN({}, {}, kK, View(p.prev, kW, kH), kK, p.prev_T_cur, cfg, &ws);
    CHECK(s.status == GNStatus::kBadInput);
    CHECK(s.t_gn == t_raw);
  }
  SUBCASE("non-finite pose") {
    Eigen::Isometry3d T = p.prev_T_cur;
    T.translation().x() = std::numeric_limits<double>::quiet_NaN();
    const GNSummary s =
        SolveTranslationGN(View(p.cur, kW, kH), {}, kK, View(p.prev, kW, kH), kK, T, cfg, &ws);
    CHECK(s.status == GNStatus::kBadInput);
  }
  SUBCASE("identical frames: stays within the step clamp of zero") {
    const GNSummary s = SolveTranslationGN(View(p.prev, kW, kH), {}, kK, View(p.prev, kW, kH), kK,
                                           Eigen::Isometry3d::Identity(), cfg, &ws);
    CHECK(s.t_gn.allFinite());
    CHECK(s.t_gn.norm() <= 3 * (cfg.step_clamp_eps + 1e-12));
  }
  SUBCASE("NaN uncertainty drops those pixels only") {
    std::vector<float> su(kW * kH, 0.0f);
    for (int i = 0; i < kW * kH; i += 2) su[i] = std::numeric_limits<float>::quiet_NaN();
    Eigen::Isometry3d noisy = p.prev_T_cur;
    noisy.translation() += Eigen::Vector3d(0.01, 0, 0);
    const GNSummary s = SolveTranslationGN(View(p.cur, kW, kH), {su.data(), su.data(), kW}, kK,
                                           View(p.prev, kW, kH), kK, noisy, cfg, &ws);
    REQUIRE(s.accepted());
    CHECK((s.t_gn - t_raw).norm() < 1e-3);
  }
}
