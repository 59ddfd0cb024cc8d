// Scale recalibration (Eqs. 9–11): η fit, φ cue with its acceptance test, log-linear factors, and an
// end-to-end recovery of an injected segment-wise scale drift through the Corrector.
#include <doctest/doctest.h>

#include <cmath>
#include <random>

#include "surecore/corrector.h"
#include "surecore/scale_recalibration.h"
#include "tests/surecore/pose_ate.h"
#include "tests/surecore/synthetic_room.h"

using namespace sure::core;
using sure::test::MakePose;
using sure::test::Room;

TEST_CASE("inverse-depth fit recovers the window/stream depth ratio despite outliers") {
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> depth(0.5f, 6.0f), unif(0, 1);
  std::normal_distribution<float> noise(0.0f, 0.01f);
  constexpr int w = 40, h = 30;
  const double eta_true = 1.7;  // window depths = η × stream depths
  std::vector<float> s0(w * h), w0(w * h), s1(w * h), w1(w * h);
  for (int i = 0; i < w * h; ++i) {
    s0[i] = depth(rng);
    w0[i] = static_cast<float>(eta_true * s0[i] * (1 + noise(rng)));
    s1[i] = depth(rng);
    w1[i] = unif(rng) < 0.15f ? depth(rng)
                              : static_cast<float>(eta_true * s1[i] * (1 + noise(rng)));  // 15 % junk
  }
  w1[0] = NAN;
  s1[1] = 0.0f;
  const DepthMap stream[2] = {{s0.data(), w, h, w}, {s1.data(), w, h, w}};
  const DepthMap window[2] = {{w0.data(), w, h, w}, {w1.data(), w, h, w}};
  ScaleConfig cfg;
  ScaleWorkspace ws;
  const InverseDepthFit f = FitInverseDepthScale(stream, window, 2, cfg, &ws);
  REQUIRE(f.ok);
  CHECK(f.valid > 2 * w * h - 20);  // window depths beyond 10 m are not in play here; only the two invalid
  CAPTURE(f.scale);
  // ρ_s = η' ρ_w with ρ = 1/depth gives η' = window/stream depth ratio = η; Huber keeps the junk at bay (1
  // %).
  CHECK(std::abs(f.scale - eta_true) < 0.01 * eta_true);
  SUBCASE("too few pixels") {
    ScaleConfig strict = cfg;
    strict.min_valid = 10 * w * h;
    const InverseDepthFit g = FitInverseDepthScale(stream, window, 2, strict, &ws);
    CHECK_FALSE(g.ok);
    CHECK(g.scale == 1.0);
  }
  SUBCASE("size mismatch skips the pair") {
    const DepthMap small{w0.data(), w - 1, h, w};
    const InverseDepthFit g = FitInverseDepthScale(stream, &small, 1, cfg, &ws);
    CHECK_FALSE(g.ok);
  }
}

TEST_CASE("translation-ratio cue and its acceptance test") {
  std::vector<Eigen::Vector3d> window(20), stream(20);
  for (int i = 0; i < 20; ++i) {
    window[i] = Eigen::Vector3d(0.1 * i, 0.02 * i * i * 0.1, std::sin(0.3 * i));
    stream[i] = 1.25 * window[i] + Eigen::Vector3d(5, -2, 1);  // stream translations 25 % too long
  }
  ScaleConfig cfg;
  const ScaleCue c = SegmentScaleCue(window.data(), stream.data(), 20, cfg);
  REQUIRE(c.accepted);
  CHECK(c.baselines == 4);
  CHECK(c.observations == 18 + 16 + 12 + 1);
  CHECK(std::abs(c.phi - 1.0 / 1.25) < 1e-12);
  CHECK(std::abs(c.spread - 1.0) < 1e-12);
  SUBCASE("too few pairs") {
    const ScaleCue d = SegmentScaleCue(window.data(), stream.data(), 3, cfg);  // only k = 2: 1 pair
    CHECK_FALSE(d.accepted);
    CHECK(d.observations == 1);
  }
  SUBCASE("inconsistent baselines are rejected") {
    // Stream jitter of 0.3 m per axis on a 0.1 m/frame path: short baselines see mostly jitter (ratio ≪ 1),
    // long ones the path (ratio ≈ 1), so the per-baseline medians disagree (q75/q25 > 1.7).
    std::mt19937 rng(11);
    std::normal_distribution<double> jitter(0.0, 0.3);
    std::vector<Eigen::Vector3d> line(20), jittered(20);
    for (int i = 0; i < 20; ++i) {
      line[i] = Eigen::Vector3d(0.1 * i, 0, 0);
      jittered[i] = line[i] + Eigen::Vector3d(jitter(rng), jitter(rng), jitter(rng));
    }
    const ScaleCue d = SegmentScaleCue(line.data(), jittered.data(), 20, cfg);
    CAPTURE(d.spread);
    CHECK(d.spread > cfg.max_spread);
    CHECK_FALSE(d.accepted);
  }
  SUBCASE("identical frames give no usable ratio") {
    std::vector<Eigen::Vector3d> same(20, Eigen::Vector3d(1, 2, 3));
    const ScaleCue d = SegmentScaleCue(window.data(), same.data(), 20, cfg);
    CHECK_FALSE(d.accepted);
    CHECK(d.phi == 1.0);
  }
}

TEST_CASE("per-edge factors interpolate in log-scale between anchors") {
  std::vector<double> f;
  EdgeScaleFactors({}, 5, &f);
  CHECK(f == std::vector<double>(5, 1.0));
  const std::vector<ScaleAnchor> a = {{10.0, std::log(2.0)}, {20.0, std::log(0.5)}};
  EdgeScaleFactors(a, 30, &f);
  CHECK(f[0] == 1.0);                   // edge 0
  CHECK(std::abs(f[1] - 2.0) < 1e-12);  // before the first anchor: its value
  CHECK(std::abs(f[10] - 2.0) < 1e-12);
  CHECK(std::abs(f[15] - 1.0) < 1e-12);  // halfway in log-scale between 2 and 0.5
  CHECK(std::abs(f[12] - std::pow(2.0, 0.6)) < 1e-12);
  CHECK(std::abs(f[29] - 0.5) < 1e-12);  // after the last: its value
}

namespace {
// A camera orbiting inside the room; ~8 mm and ~0.6° per frame.
Eigen::Isometry3d TruePose(int i) {
  const double th = 0.01 * i;
  return MakePose({0.05 * std::sin(3 * th), th, 0.0},
                  {0.8 * std::cos(th) - 0.8, 0.15 * std::sin(2 * th), 1.0 + 0.8 * std::sin(th)});
}
double SegmentScale(int i) {
  return i < 150 ? 1.0 : (i < 300 ? 1.4 : 0.8);
}
}  // namespace

TEST_CASE("scale recalibration recovers an injected segment-wise scale drift") {
  const Room room;
  const Pinhole K{30.0, 30.0, 19.5, 14.5};
  constexpr int w = 40, h = 30, n = 450;
  const double g = 2.5;  // unknown global scale of the window model
  Config cfg;
  cfg.corrector.refine_translation = false;  // isolate §5
  cfg.scale.damping = 1.0;                   // undamped: the factor should equal 1 / drift inside a segment
  Corrector corr(cfg);
  std::vector<Eigen::Isometry3d> truth(n), raw(n);
  std::vector<std::vector<float>> depth(n);
  const Eigen::Isometry3d window_world = MakePose({0.3, -0.2, 0.1}, {4, 5, 6});  // arbitrary window frame
  int windows = 0, accepted = 0;
  for (int i = 0; i < n; ++i) {
    truth[i] = TruePose(i);
    if (i == 0) {
      raw[0] = truth[0];
    } else {
      Eigen::Isometry3d e = truth[i - 1].inverse() * truth[i];
      e.translation() *= SegmentScale(i);  // the stream's translations drift; its depths keep their scale
      raw[i] = raw[i - 1] * e;
    }
    depth[i] = room.Render(truth[i], K, w, h);
    const FrameReport r = corr.AddFrame({raw[i], K, {depth[i].data(), w, h, w}, {}});
    if (r.keyframe.window_due) {
      WindowInput win;
      std::vector<std::vector<float>> wd;
      for (int id : r.keyframe.window) {
        wd.push_back(depth[id]);
        for (float& z : wd.back()) z *= static_cast<float>(g);
        Eigen::Isometry3d T = window_world * truth[id];
        T.translation() = g * T.translation();
        win.frame_ids.push_back(id);
        win.world_T_cam.push_back(T);
      }
      for (const auto& d : wd) win.depth.push_back({d.data(), w, h, w});
      const WindowReport wr = corr.AddWindow(win);
      ++windows;
      accepted += wr.accepted;
      CHECK(std::abs(wr.eta.scale - g) < 1e-3 * g);
    }
  }
  CHECK(windows == 8);  // at 20 keyframes (frame 95), then every 10 fixed keyframes
  CHECK(accepted == windows);
  const std::vector<double> f = corr.EdgeFactors();
  // Anchors whose window lies inside one segment: centres 47.5, 72.5 (s = 1), 197.5, 222.5 (1.4), 347.5,
  // 372.5 (0.8).
  CHECK(std::abs(f[60] - 1.0) < 0.02);
  CHECK(std::abs(f[210] - 1 / 1.4) < 0.02);
  CHECK(std::abs(f[360] - 1 / 0.8) < 0.02);
  const double ate_raw = sure::test::AteSim3(raw, truth, 1);
  const double ate_corr = sure::test::AteSim3(corr.CorrectedPoses(), truth, 1);
  CAPTURE(ate_raw);
  CAPTURE(ate_corr);
  CHECK(ate_corr < 0.5 * ate_raw);
}
