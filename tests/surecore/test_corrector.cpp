// The incremental Corrector: GN inside the stream, late windows from another thread, degenerate input.
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <condition_variable>
#include <cstdio>
#include <limits>
#include <mutex>
#include <queue>
#include <random>
#include <thread>

#include "surecore/corrector.h"
#include "tests/surecore/pose_ate.h"
#include "tests/surecore/synthetic_room.h"

using namespace sure::core;
using sure::test::MakePose;
using sure::test::Room;

namespace {
const Pinhole kK{40.0, 40.0, 23.5, 17.5};
constexpr int kW = 48, kH = 36;

// Looking towards a room corner (oblique planes), orbiting slowly; ~1 cm per frame.
Eigen::Isometry3d TruePose(int i) {
  const double th = 0.012 * i;
  return MakePose({-0.33, 0.45 + 0.3 * std::sin(th), 0.02},
                  {0.6 * std::cos(th) - 0.6, 0.1 * std::sin(2 * th), 0.6 * std::sin(th)});
}

struct Stream {
  std::vector<Eigen::Isometry3d> truth, raw;
  std::vector<std::vector<float>> depth;
};
Stream MakeStream(int n, double trans_noise, double drift_after_200) {
  const Room room;
  Stream s;
  std::mt19937 rng(5);
  std::normal_distribution<double> n01(0, 1);
  for (int i = 0; i < n; ++i) {
    s.truth.push_back(TruePose(i));
    if (i == 0) {
      s.raw.push_back(s.truth[0]);
    } else {
      Eigen::Isometry3d e = s.truth[i - 1].inverse() * s.truth[i];
      e.translation() = (i >= 200 ? drift_after_200 : 1.0) * e.translation() +
                        trans_noise * Eigen::Vector3d(n01(rng), n01(rng), n01(rng));
      s.raw.push_back(s.raw.back() * e);
    }
    s.depth.push_back(room.Render(s.truth[i], kK, kW, kH));
  }
  return s;
}

WindowInput MakeWindow(const Stream& s, const std::vector<int>& ids, double g,
                       std::vector<std::vector<float>>* st) {
  WindowInput w;
  st->clear();
  for (int id : ids) {
    Eigen::Isometry3d T = s.truth[id];
    T.translation() *= g;
    w.frame_ids.push_back(id);
    w.world_T_cam.push_back(T);
    st->push_back(s.depth[id]);
    for (float& z : st->back()) z *= static_cast<float>(g);
  }
  for (const auto& d : *st) w.depth.push_back({d.data(), kW, kH, kW});
  return w;
}

bool AllFinite(const std::vector<Eigen::Isometry3d>& poses) {
  for (const auto& T : poses)
    if (!T.matrix().allFinite()) return false;
  return true;
}
}  // namespace

TEST_CASE("corrector: GN in the stream lowers the ATE of noisy translations") {
  const Stream s = MakeStream(150, 0.003, 1.0);
  Config cfg;
  cfg.corrector.recalibrate_scale = false;
  Corrector corr(cfg);
  int accepted = 0;
  for (int i = 0; i < 150; ++i) {
    const FrameReport r = corr.AddFrame({s.raw[i], kK, {s.depth[i].data(), kW, kH, kW}, {}});
    CHECK(r.frame == i);
    accepted += r.gn.accepted();
  }
  CHECK(accepted > 140);
  const double ate_raw = sure::test::AteSim3(s.raw, s.truth, 1);
  const double ate_gn = sure::test::AteSim3(corr.CorrectedPoses(), s.truth, 1);
  CAPTURE(ate_raw);
  CAPTURE(ate_gn);
  CHECK(ate_gn < 0.98 * ate_raw);  // μ = 0.04 moves each edge 4 % of the way to the exact GN answer
  // Without any correction the chain reproduces the raw poses.
  Config off;
  off.corrector.refine_translation = false;
  off.corrector.recalibrate_scale = false;
  Corrector plain(off);
  for (int i = 0; i < 150; ++i) (void)plain.AddFrame({s.raw[i], kK, {s.depth[i].data(), kW, kH, kW}, {}});
  const auto poses = plain.CorrectedPoses();
  for (int i = 0; i < 150; i += 7) CHECK((poses[i].matrix() - s.raw[i].matrix()).norm() < 1e-9);
}

TEST_CASE("corrector: windows delivered late from another thread give the same result as in-line ones") {
  const int n = 320;
  const Stream s = MakeStream(n, 0.0, 1.3);
  Config cfg;
  cfg.corrector.refine_translation = false;
  // In-line reference.
  Corrector inline_corr(cfg);
  std::vector<std::vector<float>> st;
  int windows = 0;
  for (int i = 0; i < n; ++i) {
    const FrameReport r = inline_corr.AddFrame({s.raw[i], kK, {s.depth[i].data(), kW, kH, kW}, {}});
    if (r.keyframe.window_due) {
      ++windows;
      const WindowReport wr = inline_corr.AddWindow(MakeWindow(s, r.keyframe.window, 2.0, &st));
      CHECK(wr.accepted);
    }
  }
  REQUIRE(windows >= 4);
  // Worker thread: windows queued by the stream, answered whenever the worker gets to them.
  Corrector corr(cfg);
  std::mutex m;
  std::condition_variable cv;
  std::queue<std::vector<int>> jobs;
  bool done = false;
  int answered = 0;
  std::thread worker([&] {
    std::vector<std::vector<float>> wst;
    for (;;) {
      std::vector<int> ids;
      {
        std::unique_lock<std::mutex> lock(m);
        cv.wait(lock, [&] { return done || !jobs.empty(); });
        if (jobs.empty()) return;
        ids = jobs.front();
        jobs.pop();
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(2));  // the window model takes a while
      const WindowReport wr = corr.AddWindow(MakeWindow(s, ids, 2.0, &wst));
      if (wr.accepted) {
        ++answered;
      } else {
        std::printf("window [%d, %d] rejected: %s (pairs %d)\n", ids.front(), ids.back(), wr.reason,
                    wr.pairs);
      }
    }
  });
  for (int i = 0; i < n; ++i) {
    const FrameReport r = corr.AddFrame({s.raw[i], kK, {s.depth[i].data(), kW, kH, kW}, {}});
    if (r.keyframe.window_due) {
      std::lock_guard<std::mutex> lock(m);
      jobs.push(r.keyframe.window);
      cv.notify_one();
    }
    (void)corr.CorrectedPoses();  // reading while the worker writes
  }
  {
    std::lock_guard<std::mutex> lock(m);
    done = true;
    cv.notify_one();
  }
  worker.join();
  CHECK(answered == windows);
  const auto a = inline_corr.CorrectedPoses(), b = corr.CorrectedPoses();
  REQUIRE(a.size() == b.size());
  for (size_t i = 0; i < a.size(); ++i) CHECK((a[i].matrix() - b[i].matrix()).norm() < 1e-12);
  // And the drift after frame 200 was corrected.
  CHECK(sure::test::AteSim3(b, s.truth, 1) < 0.5 * sure::test::AteSim3(s.raw, s.truth, 1));
}

TEST_CASE("corrector: degenerate input never produces a non-finite pose") {
  const Stream s = MakeStream(40, 0.0, 1.0);
  Corrector corr;
  std::vector<float> nan_depth(kW * kH, std::numeric_limits<float>::quiet_NaN()), zero_depth(kW * kH, 0.0f);
  for (int i = 0; i < 40; ++i) {
    FrameInput in{s.raw[i], kK, {s.depth[i].data(), kW, kH, kW}, {}};
    if (i == 5) in.world_T_cam.translation().x() = std::numeric_limits<double>::quiet_NaN();
    if (i == 8) in.depth = {nan_depth.data(), kW, kH, kW};
    if (i == 9) in.depth = {zero_depth.data(), kW, kH, kW};
    if (i == 12) in.depth = {};
    if (i == 20) in.world_T_cam = s.raw[19];  // identical frames
    const FrameReport r = corr.AddFrame(in);
    if (i == 5) {
      CHECK(r.pose_replaced);
      CHECK_FALSE(r.gn_run);
    }
    if (i == 8 || i == 9) {
      CHECK(r.gn.status == GNStatus::kNoValidPixels);
      CHECK(std::string(r.gn.reason).size() > 0);
    }
    if (i == 10) CHECK(r.gn.status == GNStatus::kNoValidPixels);  // previous depth was all zero
    if (i == 12) CHECK(std::string(r.note) == "no depth for this frame");
    if (i == 13) CHECK(std::string(r.note) == "no depth for the previous frame");
  }
  const auto poses = corr.CorrectedPoses();
  CHECK(poses.size() == 40);
  CHECK(AllFinite(poses));
  CHECK((poses[5].translation() - poses[4].translation()).norm() < 1e-12);  // the NaN frame repeats frame 4
  SUBCASE("windows with too few pairs or bad ids are rejected and change nothing") {
    std::vector<std::vector<float>> st;
    const auto before = corr.CorrectedPoses();
    WindowReport r = corr.AddWindow(MakeWindow(s, {0}, 2.0, &st));
    CHECK_FALSE(r.accepted);
    r = corr.AddWindow(MakeWindow(s, {0, 5, 10}, 2.0, &st));  // 3 keyframes: too few ratio observations
    CHECK_FALSE(r.accepted);
    CHECK(std::string(r.reason).size() > 0);
    r = corr.AddWindow(MakeWindow(s, {10, 5}, 2.0, &st));
    CHECK_FALSE(r.accepted);
    WindowInput late = MakeWindow(s, {0, 5}, 2.0, &st);
    late.frame_ids = {0, 500};
    r = corr.AddWindow(late);
    CHECK_FALSE(r.accepted);
    CHECK(std::string(r.reason) == "window refers to a frame not fed yet");
    CHECK(corr.anchors().empty());
    const auto after = corr.CorrectedPoses();
    for (size_t i = 0; i < after.size(); ++i) CHECK(after[i].matrix() == before[i].matrix());
  }
}

TEST_CASE("corrector: a window over frames it kept no depth for pairs with the stream depths given with it") {
  const int n = 320;
  const Stream s = MakeStream(n, 0.0, 1.3);
  Config cfg;
  cfg.corrector.refine_translation = false;
  Corrector corr(cfg);
  std::vector<int> ids;  // frames next to the corrector's keyframes, never keyframes themselves
  for (int i = 0; i < n; ++i) {
    const FrameReport r = corr.AddFrame({s.raw[i], kK, {s.depth[i].data(), kW, kH, kW}, {}});
    if (r.keyframe.window_due && ids.empty())
      for (int id : r.keyframe.window) ids.push_back(id - 1 >= 0 ? id - 1 : id + 1);
  }
  REQUIRE(ids.size() >= 8);
  std::sort(ids.begin(), ids.end());
  ids.erase(std::unique(ids.begin(), ids.end()), ids.end());
  std::vector<std::vector<float>> st;
  WindowInput w = MakeWindow(s, ids, 2.0, &st);
  const WindowReport without = corr.AddWindow(w);
  CHECK_FALSE(without.accepted);
  CHECK(without.pairs < static_cast<int>(ids.size()));
  for (int id : ids) w.stream_depth.push_back({s.depth[id].data(), kW, kH, kW});
  const WindowReport with = corr.AddWindow(w);
  CHECK(with.pairs == static_cast<int>(ids.size()));
  CHECK(with.accepted);
  CHECK(std::abs(with.eta.scale - 2.0) < 2e-3);  // window depths = 2 × stream depths: η = 2
}

TEST_CASE(
    "corrector: ForEachPose from a frame is the stage trajectory's tail; a later window keeps the poses "
    "up to the latest anchor") {
  const int n = 320;
  const Stream s = MakeStream(n, 0.002, 1.3);
  Corrector corr{Config{}};
  std::vector<std::vector<float>> st;
  std::vector<Eigen::Isometry3d> before;
  int settled = 0, checked = 0;
  for (int i = 0; i < n; ++i) {
    const FrameReport r = corr.AddFrame({s.raw[i], kK, {s.depth[i].data(), kW, kH, kW}, {}});
    if (!r.keyframe.window_due) continue;
    before = corr.CorrectedPoses();
    REQUIRE(corr.AddWindow(MakeWindow(s, r.keyframe.window, 2.0, &st)).accepted);
    const std::vector<Eigen::Isometry3d> after = corr.CorrectedPoses();
    for (int k = 0; k < settled; ++k, ++checked) CHECK(after[k].matrix() == before[k].matrix());
    settled = static_cast<int>(std::floor(corr.anchors().back().frame)) + 1;
  }
  CHECK(checked > 100);
  for (const Stage stage : {Stage::raw, Stage::gn, Stage::scale, Stage::full}) {
    const std::vector<Eigen::Isometry3d> all = corr.StageTrajectory(stage);
    REQUIRE(all.size() == static_cast<size_t>(n));
    for (const int from : {0, 1, n / 2, n - 1, n}) {
      CAPTURE(from);
      int next = from;
      corr.ForEachPose(stage, from, [&](int frame, const Eigen::Isometry3d& T) {
        CHECK(frame == next++);
        CHECK(T.matrix() == all[frame].matrix());
      });
      CHECK(next == n);
    }
  }
}
