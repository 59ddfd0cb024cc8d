// The Corrector's online loop closure (§6): retrieval at keyframes, ICP verification on the stored
// down-sampled keyframe depths or runner-supplied measurements, Sim(3) PGO in CorrectedPoses(). Synthetic
// revisit in a box room (truth known exactly) and the real 7-Scenes revisit (frames ~620–680 ↔ ~165–185).
#include <doctest/doctest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <functional>
#include <memory>
#include <random>

#include "surecore/corrector.h"
#include "surecore/io/image_io.h"
#include "tests/surecore/pose_ate.h"
#include "tests/surecore/sevenscenes_sim.h"
#include "tests/surecore/synthetic_room.h"
#include "tests/test_support.h"

using namespace sure::core;
using sure::test::MakePose;
using sure::test::Room;

namespace {
const Pinhole kK{120.0, 120.0, 95.5, 71.5};
constexpr int kW = 192, kH = 144;
constexpr int kFrames = 230;  // 1.15 turns: keyframes 200–225 revisit 0–25

// A circle of radius 0.7 m in the x–z plane (one turn = 200 frames, 2.2 cm per frame), always looking towards
// the same room corner (oblique planes: translation observable by ICP).
Eigen::Isometry3d TruePose(int i) {
  const double th = 2 * M_PI * i / 200.0;
  return MakePose({-0.33, 0.45, 0.02},
                  {0.7 * std::cos(th) - 0.3, 0.05 * std::sin(th), 0.7 * std::sin(th) + 1.0});
}

// A place descriptor: random Fourier features of the true position (a stand-in for an image descriptor:
// similar places → similar descriptors).
Eigen::VectorXf PlaceDescriptor(const Eigen::Vector3d& p) {
  static const auto features = [] {
    std::mt19937 rng(99);
    std::normal_distribution<double> nd(0, 1);
    std::uniform_real_distribution<double> ud(0, 2 * M_PI);
    std::vector<std::pair<Eigen::Vector3d, double>> f(128);
    for (auto& [w, b] : f) w = Eigen::Vector3d(nd(rng), nd(rng), nd(rng)) * 2.0, b = ud(rng);
    return f;
  }();
  Eigen::VectorXf d(features.size());
  for (size_t k = 0; k < features.size(); ++k)
    d[k] = float(std::cos(features[k].first.dot(p) + features[k].second));
  return d;
}

struct Revisit {
  std::vector<Eigen::Isometry3d> truth, raw;
  std::vector<std::vector<float>> depth;
  std::vector<Eigen::VectorXf> desc;
};

// Raw odometry drifts: translations × (1 + 0.3 k/n) and a yaw bias of 1 mrad per frame.
Revisit MakeRevisit() {
  const Room room;
  Revisit s;
  for (int i = 0; i < kFrames; ++i) {
    s.truth.push_back(TruePose(i));
    if (i == 0) {
      s.raw.push_back(s.truth[0]);
    } else {
      Eigen::Isometry3d e = s.truth[i - 1].inverse() * s.truth[i];
      e.translation() *= 1.0 + 0.3 * i / kFrames;
      e.linear() = e.linear() * Eigen::AngleAxisd(1e-3, Eigen::Vector3d::UnitY()).toRotationMatrix();
      s.raw.push_back(s.raw.back() * e);
    }
    s.depth.push_back(room.Render(s.truth[i], kK, kW, kH));
    s.desc.push_back(PlaceDescriptor(s.truth[i].translation()));
  }
  return s;
}

Config LoopOnlyConfig() {
  Config cfg;
  cfg.corrector.refine_translation = false;  // isolate the loop stage
  cfg.corrector.recalibrate_scale = false;
  cfg.loop.enabled = true;
  cfg.loop.min_stored_width = 48;  // store every 4th pixel of these 192 × 144 maps (48 × 36)
  return cfg;
}

FrameInput Input(const Revisit& s, int i) {
  FrameInput in;
  in.world_T_cam = s.raw[i];
  in.K = kK;
  in.depth = {s.depth[i].data(), kW, kH, kW};
  in.descriptor = s.desc[i];
  return in;
}
// The exact relative pose of a candidate's two ends, reported with strong support.
LoopMeasurement TrueLoop(const Revisit& s, const LoopCandidate& c) {
  LoopMeasurement m;
  m.i = c.match;
  m.j = c.query;
  m.i_T_j = Sim3(s.truth[c.match].inverse() * s.truth[c.query]);
  m.inliers = 3000;
  m.inlier_ratio = 0.8;
  m.rmse = 0.005;
  m.min_eigenvalue = 0.01;
  return m;
}

}  // namespace

TEST_CASE("corrector loop: the online corrector closes a synthetic revisit by ICP and lowers the ATE") {
  const Revisit s = MakeRevisit();
  Corrector corr(LoopOnlyConfig());
  int decided_in_reports = 0;
  for (int i = 0; i < kFrames; ++i) {
    const FrameReport r = corr.AddFrame(Input(s, i));
    decided_in_reports += static_cast<int>(r.loops.size());
    CHECK(r.loop_requests.empty());  // ICP mode answers in place
    for (const LoopRecord& l : r.loops) {
      CAPTURE(l.i);
      CAPTURE(l.j);
      CHECK(l.j == i);
      CHECK(l.decided);
    }
  }
  const std::vector<LoopRecord> loops = corr.loops();
  CHECK(static_cast<int>(loops.size()) == decided_in_reports);
  int accepted = 0;
  for (const LoopRecord& l : loops) {
    std::printf("  synthetic loop %3d <- %3d sim %.3f: %s (inliers %d, rmse %.4f)\n", l.i, l.j, l.similarity,
                l.reason.c_str(), l.inliers, l.rmse);
    if (!l.accepted) continue;
    ++accepted;
    // Accepted measurements are the true relative motion (exact depth: ICP to well below a millimetre).
    const Eigen::Isometry3d t_i_T_j = s.truth[l.i].inverse() * s.truth[l.j];
    CHECK((l.i_T_j.t - t_i_T_j.translation()).norm() < 1e-3);
    CHECK(so3_log(l.i_T_j.R.transpose() * t_i_T_j.linear()).norm() < 1e-3);
  }
  REQUIRE(accepted > 0);
  CHECK(corr.loops_accepted() == accepted);
  CHECK(corr.last_pgo().ok());
  const double ate_raw = sure::test::AteSim3(s.raw, s.truth, 1);
  const std::vector<Eigen::Isometry3d> poses = corr.CorrectedPoses();
  REQUIRE(poses.size() == s.truth.size());
  for (const auto& T : poses) REQUIRE(T.matrix().allFinite());
  const double ate_loop = sure::test::AteSim3(poses, s.truth, 1);
  std::printf("synthetic revisit: %d loops accepted of %zu; ATE %.4f -> %.4f m\n", accepted, loops.size(),
              ate_raw, ate_loop);
  CHECK(ate_loop < 0.5 * ate_raw);

  // The same stream without loop closure reproduces the raw chain (loop stage off = no change).
  Config off = LoopOnlyConfig();
  off.loop.enabled = false;
  Corrector plain(off);
  for (int i = 0; i < kFrames; ++i) (void)plain.AddFrame(Input(s, i));
  CHECK(plain.loops().empty());
  CHECK(sure::test::AteSim3(plain.CorrectedPoses(), s.truth, 1) == doctest::Approx(ate_raw).epsilon(1e-9));

  // Memory: the loop depth of a keyframe is every 4th pixel in both axes, with the matching intrinsics.
  std::vector<float> d;
  int w = 0, h = 0;
  Pinhole K;
  REQUIRE(corr.LoopDepth(0, &d, &w, &h, &K));
  CHECK(w == kW / 4);
  CHECK(h == kH / 4);
  CHECK(K.fx == doctest::Approx(kK.fx / 4));
  CHECK(d[1 * w + 3] == s.depth[0][4 * kW + 12]);
  CHECK_FALSE(corr.LoopDepth(3, &d, &w, &h, &K));  // not a keyframe
}

TEST_CASE("corrector loop: runner-supplied measurements: a true one is accepted, a wrong one rejected") {
  const Revisit s = MakeRevisit();
  Config cfg = LoopOnlyConfig();
  cfg.loop.verify_by_icp = false;
  Corrector corr(cfg);
  std::vector<LoopCandidate> requests;
  for (int i = 0; i < kFrames; ++i) {
    const FrameReport r = corr.AddFrame(Input(s, i));
    CHECK(r.loops.empty());
    requests.insert(requests.end(), r.loop_requests.begin(), r.loop_requests.end());
  }
  REQUIRE(!requests.empty());
  for (const LoopRecord& l : corr.loops()) CHECK(l.reason == "pending");
  CHECK(corr.loops_accepted() == 0);
  const std::vector<Eigen::Isometry3d> before = corr.CorrectedPoses();

  const LoopCandidate c = requests.front();
  const LoopMeasurement truth = TrueLoop(s, c);

  // Wrong measurements: the relative pose rotated by 1 rad, or shifted by 1 m, or joining unfed frames.
  LoopMeasurement rotated = truth;
  rotated.i_T_j.R = truth.i_T_j.R * Eigen::AngleAxisd(1.0, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  LoopRecord r = corr.AddLoopMeasurement(rotated);
  CHECK_FALSE(r.accepted);
  CHECK(r.similarity == doctest::Approx(c.similarity));  // it answered the pending request
  CHECK(r.reason.find("rotation disagrees") != std::string::npos);
  LoopMeasurement shifted = truth;
  shifted.i_T_j.t += Eigen::Vector3d(1.0, 0, 0);
  r = corr.AddLoopMeasurement(shifted);
  CHECK_FALSE(r.accepted);
  CHECK(r.reason.find("translation disagrees") != std::string::npos);
  LoopMeasurement unfed = truth;
  unfed.j = kFrames + 10;
  r = corr.AddLoopMeasurement(unfed);
  CHECK_FALSE(r.accepted);
  CHECK(r.reason.find("frames fed") != std::string::npos);
  CHECK(corr.loops_accepted() == 0);
  const std::vector<Eigen::Isometry3d> after_wrong = corr.CorrectedPoses();
  for (size_t k = 0; k < before.size(); ++k) CHECK(after_wrong[k].matrix() == before[k].matrix());

  // The true measurement answers the pending request in place and lowers the ATE.
  r = corr.AddLoopMeasurement(truth);
  CHECK(r.accepted);
  CHECK(corr.loops_accepted() == 1);
  const double ate_before = sure::test::AteSim3(before, s.truth, 1);
  const double ate_after = sure::test::AteSim3(corr.CorrectedPoses(), s.truth, 1);
  CAPTURE(ate_before);
  CAPTURE(ate_after);
  CHECK(ate_after < 0.7 * ate_before);
  // Frames streamed after the optimisation are chained from the last optimised node (no re-run needed).
  CHECK(corr.CorrectedPoses().size() == before.size());
}

TEST_CASE("corrector loop: a window measurement (relative pose / eta, depth support) is exact on truth") {
  const Revisit s = MakeRevisit();
  const int i = 5, j = 200;
  const double g = 1.7;  // the window's unknown global scale
  const Eigen::Isometry3d A = MakePose({0.3, -0.8, 0.2}, {1.0, 2.0, -0.5});  // the window's world frame
  auto window_pose = [&](int k) {
    Eigen::Isometry3d T = A * s.truth[k];
    T.translation() *= g;
    return T;
  };
  std::vector<float> wi = s.depth[i], wj = s.depth[j];
  for (float& z : wi) z *= static_cast<float>(g);
  for (float& z : wj) z *= static_cast<float>(g);
  WindowLoopInput in;
  in.i = i;
  in.j = j;
  in.window_T_i = window_pose(i);
  in.window_T_j = window_pose(j);
  in.window_i = {wi.data(), kW, kH, kW};
  in.window_j = {wj.data(), kW, kH, kW};
  in.stream_i = {s.depth[i].data(), kW, kH, kW};
  in.stream_j = {s.depth[j].data(), kW, kH, kW};
  in.K_i = in.K_j = kK;
  const ScaleConfig sc;
  const WindowLoopResult r = MeasurementFromWindow(in, sc);
  REQUIRE_MESSAGE(r.ok, r.reason);
  CHECK(r.eta == doctest::Approx(g).epsilon(1e-4));
  const Eigen::Isometry3d t_i_T_j = s.truth[i].inverse() * s.truth[j];
  CHECK((r.measurement.i_T_j.t - t_i_T_j.translation()).norm() < 1e-4);
  CHECK(so3_log(r.measurement.i_T_j.R.transpose() * t_i_T_j.linear()).norm() < 1e-6);
  CHECK(r.measurement.inliers > kW * kH / 2);
  CHECK(r.measurement.inlier_ratio > 0.95);
  CHECK(r.measurement.rmse < 1e-3);  // bilinear lookup on planar walls: exact up to interpolation
  CHECK(VerifyLoop(r.measurement, Sim3(t_i_T_j), LoopVerifyConfig{}).accepted);
  // A wrong window pose of j (0.2 rad off) finds less support and is rejected.
  WindowLoopInput bad = in;
  bad.window_T_j.linear() = bad.window_T_j.linear() * Eigen::AngleAxisd(0.2, Eigen::Vector3d::UnitY());
  const WindowLoopResult rb = MeasurementFromWindow(bad, sc);
  REQUIRE(rb.ok);
  CAPTURE(rb.measurement.inlier_ratio);
  CHECK(rb.measurement.inlier_ratio <
        0.7 * r.measurement.inlier_ratio);  // a box room: big planes still overlap
  const LoopDecision db = VerifyLoop(rb.measurement, Sim3(t_i_T_j), LoopVerifyConfig{});
  MESSAGE("window measurement 0.2 rad off: inlier ratio ", rb.measurement.inlier_ratio, " vs ",
          r.measurement.inlier_ratio, ", rmse ", rb.measurement.rmse, ": ", db.reason);
  CHECK_FALSE(db.accepted);
  // Mismatched sizes give a reason, no measurement.
  WindowLoopInput odd = in;
  odd.window_j.w = kW / 2;
  const WindowLoopResult ro = MeasurementFromWindow(odd, sc);
  CHECK_FALSE(ro.ok);
  CHECK(!ro.reason.empty());
}

namespace {

// The loop windows of the tests below: the truth at scale kWindowScale in another frame.
constexpr double kWindowScale = 1.7;
Eigen::Isometry3d WindowPose(const Revisit& s, int k) {
  Eigen::Isometry3d T = MakePose({0.3, -0.8, 0.2}, {1.0, 2.0, -0.5}) * s.truth[k];
  T.translation() *= kWindowScale;
  return T;
}

// Streams the revisit through a corrector that leaves its loop requests to the runner
// (!loop.verify_by_icp); `answer` answers each, and each answer must be accepted. The requests answered.
int StreamAnsweringLoops(const Revisit& s, Corrector* corr,
                         const std::function<LoopRecord(const LoopCandidate&)>& answer) {
  int answered = 0;
  for (int f = 0; f < kFrames; ++f) {
    const FrameReport r = corr->AddFrame(Input(s, f));
    for (const LoopCandidate& c : r.loop_requests) {
      const LoopRecord rec = answer(c);
      CAPTURE(rec.reason);
      CHECK(rec.accepted);
      ++answered;
    }
  }
  return answered;
}

Config WindowAnsweredConfig() {
  Config cfg = LoopOnlyConfig();
  cfg.loop.verify_by_icp = false;
  return cfg;
}

}  // namespace

TEST_CASE("corrector loop: requests answered from window predictions on the stored depths close the loop") {
  // What `suremap run --loop-closure` does: a window (here the truth at scale 1.7 in another frame) over the
  // two ends, sub-sampled to the stored loop depth, η-scaled relative pose -> AddLoopMeasurement.
  const Revisit s = MakeRevisit();
  const Config cfg = WindowAnsweredConfig();
  Corrector corr(cfg);
  const double g = kWindowScale;
  const int answered = StreamAnsweringLoops(s, &corr, [&](const LoopCandidate& c) {
    WindowLoopInput in;
    in.i = c.match;
    in.j = c.query;
    std::vector<float> si, sj, wi, wj;
    int w = 0, h = 0;
    REQUIRE(corr.LoopDepth(c.match, &si, &w, &h, &in.K_i));
    REQUIRE(corr.LoopDepth(c.query, &sj, &w, &h, &in.K_j));
    const int step = kW / w;
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x) {
        wi.push_back(static_cast<float>(g * s.depth[c.match][(y * step) * kW + x * step]));
        wj.push_back(static_cast<float>(g * s.depth[c.query][(y * step) * kW + x * step]));
      }
    in.window_T_i = WindowPose(s, c.match);
    in.window_T_j = WindowPose(s, c.query);
    in.window_i = {wi.data(), w, h, w};
    in.window_j = {wj.data(), w, h, w};
    in.stream_i = {si.data(), w, h, w};
    in.stream_j = {sj.data(), w, h, w};
    const WindowLoopResult m = MeasurementFromWindow(in, cfg.scale);
    REQUIRE_MESSAGE(m.ok, m.reason);
    return corr.AddLoopMeasurement(m.measurement);
  });
  REQUIRE(answered > 0);
  CHECK(corr.loops_accepted() == answered);
  for (const LoopRecord& l : corr.loops()) CHECK(l.decided);
  const double ate_raw = sure::test::AteSim3(s.raw, s.truth, 1);
  const double ate_loop = sure::test::AteSim3(corr.CorrectedPoses(), s.truth, 1);
  std::printf("synthetic revisit, window-verified loops: %d accepted; ATE %.4f -> %.4f m\n", answered,
              ate_raw, ate_loop);
  CHECK(ate_loop < 0.5 * ate_raw);
}

TEST_CASE("corrector loop: a late window re-runs the PGO: same result as windows applied in line") {
  const Revisit s = MakeRevisit();
  std::vector<std::vector<float>> storage;
  auto window = [&](const std::vector<int>& ids) {
    WindowInput w;
    storage.clear();
    for (int id : ids) {
      Eigen::Isometry3d T = s.truth[id];
      T.translation() *= 2.0;
      w.frame_ids.push_back(id);
      w.world_T_cam.push_back(T);
      storage.push_back(s.depth[id]);
      for (float& z : storage.back()) z *= 2.0f;
    }
    for (const auto& d : storage) w.depth.push_back({d.data(), kW, kH, kW});
    return w;
  };
  Config cfg = LoopOnlyConfig();
  cfg.corrector.recalibrate_scale = true;
  cfg.loop.verify_by_icp = false;
  Corrector inline_corr(cfg), late_corr(cfg);
  std::vector<std::vector<int>> late_windows;
  int windows_accepted = 0, loops = 0;
  bool changed_by_late_window = false;
  for (int f = 0; f < kFrames; ++f) {
    const FrameReport a = inline_corr.AddFrame(Input(s, f));
    if (a.keyframe.window_due) windows_accepted += inline_corr.AddWindow(window(a.keyframe.window)).accepted;
    for (const LoopCandidate& c : a.loop_requests)
      loops += inline_corr.AddLoopMeasurement(TrueLoop(s, c)).accepted;
    const FrameReport b = late_corr.AddFrame(Input(s, f));
    if (b.keyframe.window_due) late_windows.push_back(b.keyframe.window);
    for (const LoopCandidate& c : b.loop_requests) (void)late_corr.AddLoopMeasurement(TrueLoop(s, c));
  }
  REQUIRE(loops > 0);
  REQUIRE(windows_accepted > 0);
  CHECK(late_corr.loops_accepted() == loops);
  for (const auto& ids : late_windows) {  // all windows arrive after the loops were accepted
    const std::vector<Eigen::Isometry3d> before = late_corr.CorrectedPoses();
    const WindowReport r = late_corr.AddWindow(window(ids));
    CHECK(r.accepted);
    const std::vector<Eigen::Isometry3d> after = late_corr.CorrectedPoses();
    changed_by_late_window |= (after.back().translation() - before.back().translation()).norm() > 1e-6;
  }
  CHECK(changed_by_late_window);
  CHECK(late_corr.last_pgo().ok());
  const auto a = inline_corr.CorrectedPoses(), b = late_corr.CorrectedPoses();
  REQUIRE(a.size() == b.size());
  double worst = 0;
  for (size_t k = 0; k < a.size(); ++k) worst = std::max(worst, (a[k].matrix() - b[k].matrix()).norm());
  CHECK(worst < 1e-6);  // the same graph, optimised from the same chain (PGO tolerance 1e-12)
}

TEST_CASE("corrector loop: 7-Scenes online loop closure lowers the ATE of the simulated stream") {
  const std::string rel = "data/7scenes-700";
  if (!sure::test::have_shared(rel + "/frame-000699.color.jpg")) return;
  sure::test::SevenScenesData data;
  std::string error;
  REQUIRE_MESSAGE(
      sure::test::LoadSevenScenes((sure::test::shared_dir() / rel).string(), 700, 1, 4, &data, &error),
      error);
  const int n = static_cast<int>(data.gt.size());
  const sure::test::StreamSimulator sim(data, {});
  // Model-free descriptors of the fixed keyframes (every 5th frame), from the colour images.
  std::vector<Eigen::VectorXf> desc(n);
  for (int k = 0; k < n; k += 5) {
    sure::ImageU8 im;
    REQUIRE(sure::test::seven_scenes::ReadColor(sure::test::seven_scenes::FramePath(k, "color.jpg"), 1, &im));
    desc[k] = ColorHistogramDescriptor(im.rgb.data(), im.width, im.height);
  }
  auto run = [&](bool loops, std::unique_ptr<Corrector>* keep) {
    Config cfg;
    cfg.gn.pixel_stride = 1;
    cfg.loop.enabled = loops;
    // The offline recipe of test_loop.cpp: revisits > 100 frames apart, several candidates per revisit.
    cfg.loop.retrieval.min_gap = 100;
    cfg.loop.retrieval.nms_radius = 10;
    cfg.loop.retrieval.top_k = 3;
    cfg.loop.retrieval.min_similarity = 0.8;
    // The simulated depth is already 160×120 (every 4th pixel of 640×480): the corrector stores it as is
    // (min_stored_width) and ICP runs with strides 1, 2, 4 on it, the offline recipe's 4, 8, 16 at 640×480.
    auto corr = std::make_unique<Corrector>(cfg);
    // Windows 7 frames late.
    sure::test::FeedStream(sim, n, 7, corr.get(), [&](int i, FrameInput* in) { in->descriptor = desc[i]; });
    const double ate = sure::test::AteSim3(corr->CorrectedPoses(), data.gt, 1);
    *keep = std::move(corr);
    return ate;
  };
  std::unique_ptr<Corrector> off, on;
  const auto t0 = std::chrono::steady_clock::now();
  const double ate_off = run(false, &off);
  const auto t1 = std::chrono::steady_clock::now();
  const double ate_on = run(true, &on);
  const auto t2 = std::chrono::steady_clock::now();
  int accepted = 0, in_window = 0;
  std::vector<double> errs;
  for (const LoopRecord& l : on->loops()) {
    const Eigen::Isometry3d gt_i_T_j = data.gt[l.i].inverse() * data.gt[l.j];
    const double err = (l.i_T_j.t - gt_i_T_j.translation()).norm();
    std::printf(
        "  7-Scenes loop %3d <- %3d sim %.3f: %s (inliers %d, rmse %.4f) GT distance %.3f m, "
        "measurement vs GT %.3f m\n",
        l.i, l.j, l.similarity, l.reason.c_str(), l.inliers, l.rmse, gt_i_T_j.translation().norm(), err);
    if (!l.accepted) continue;
    ++accepted;
    errs.push_back(err);
    in_window += (l.j >= 615 && l.j <= 685 && l.i >= 160 && l.i <= 195);
  }
  std::sort(errs.begin(), errs.end());
  const double median_err = errs.empty() ? NAN : errs[errs.size() / 2];
  std::printf(
      "7-Scenes online corrector (GN + scale recalibration): loops off ATE %.4f m (%.1f s); loops on ATE "
      "%.4f m "
      "(%.1f s), %.0f %% lower: %d of %zu candidates accepted (%d in the 620-680 <-> 165-185 window), median "
      "loop translation error vs GT %.3f m\n",
      ate_off, std::chrono::duration<double>(t1 - t0).count(), ate_on,
      std::chrono::duration<double>(t2 - t1).count(), 100.0 * (1.0 - ate_on / ate_off), accepted,
      on->loops().size(), in_window, median_err);
  CHECK(off->loops().empty());
  REQUIRE(accepted > 0);
  CHECK(median_err < 0.05);  // accepted loops agree with the ground truth to a few cm (median)
  CHECK(in_window > 0);
  CHECK(on->last_pgo().ok());
  CHECK(ate_on < 0.9 * ate_off);
}

TEST_CASE("corrector loop: AddWindowLoop measures a loop window's full-resolution depths in one call") {
  // The same requests answered by Corrector::AddWindowLoop: the window's depths at full resolution,
  // sub-sampled by the corrector itself.
  const Revisit s = MakeRevisit();
  Corrector corr(WindowAnsweredConfig());
  const int answered = StreamAnsweringLoops(s, &corr, [&](const LoopCandidate& c) {
    std::vector<float> wi(s.depth[c.match].size()), wj(s.depth[c.query].size());
    for (size_t p = 0; p < wi.size(); ++p) wi[p] = static_cast<float>(kWindowScale * s.depth[c.match][p]);
    for (size_t p = 0; p < wj.size(); ++p) wj[p] = static_cast<float>(kWindowScale * s.depth[c.query][p]);
    LoopWindow lw;
    lw.i = c.match;
    lw.j = c.query;
    lw.window_T_i = WindowPose(s, c.match);
    lw.window_T_j = WindowPose(s, c.query);
    lw.depth_i = {wi.data(), kW, kH, kW};
    lw.depth_j = {wj.data(), kW, kH, kW};
    return corr.AddWindowLoop(lw);
  });
  REQUIRE(answered > 0);
  CHECK(corr.loops_accepted() == answered);
  CHECK(sure::test::AteSim3(corr.CorrectedPoses(), s.truth, 1) <
        0.5 * sure::test::AteSim3(s.raw, s.truth, 1));
  // An end without a stored loop depth (frame 3 is no keyframe) is rejected with the reason.
  LoopWindow none;
  none.i = 3;
  none.j = kFrames - 1;
  const LoopRecord rec = corr.AddWindowLoop(none);
  CHECK_FALSE(rec.accepted);
  CHECK(rec.reason == "no stored stream depth at a loop end");
  // The stage trajectories: raw is the raw stream, full the corrected (loop-closed) poses.
  const std::vector<Eigen::Isometry3d> raw = corr.StageTrajectory(Stage::raw),
                                       full = corr.StageTrajectory(Stage::full);
  const std::vector<Eigen::Isometry3d> raw_poses = corr.RawPoses(), corrected = corr.CorrectedPoses();
  REQUIRE(raw.size() == raw_poses.size());
  REQUIRE(full.size() == corrected.size());
  for (size_t k = 0; k < raw.size(); ++k) {
    CHECK(raw[k].matrix() == raw_poses[k].matrix());
    CHECK(full[k].matrix() == corrected[k].matrix());
  }
  CHECK(corr.StageTrajectory(Stage::gn).size() == raw.size());
}
