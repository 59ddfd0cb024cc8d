// Test helper: the simulated SURE-Map pipeline on real 7-Scenes data (ground-truth depth and poses). Loads
// the frames, simulates a streaming model's errors, and runs the Corrector stage by stage, so further stages
// (loop closure on the revisit 620–680 ↔ 165–185) can be appended to the same run by another test.
//
// Simulated streaming model (seeded, deterministic):
// clang-format off
//   depth:  the sensor depth × a smooth error field (RMS depth_noise) × (1 + N(0, white_noise)); outlier
//           blocks (× U(0.7, 1.3)) marked uncertain (σ = outlier_sigma px; others σ = 1 px) — the σ head's job;
//   poses:  relative rotations × exp(N(0, rot_noise) per axis + a rot_drift bias) (exact by default); relative
//           translations × a segment-wise scale drift + N(0, trans_noise) per axis (with drift_depth the
//           depth too); a few bad frames whose pose is offset by bad_offset (the next frame is fine again);
//   window: for each requested keyframe, the true pose and depth at an unknown global scale g in an arbitrary
//           world frame, with noise ("locally exact geometry").
// clang-format on
#pragma once

#include <Eigen/Geometry>
#include <cmath>
#include <functional>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "surecore/corrector.h"
#include "surecore/lie.h"
#include "tests/seven_scenes.h"
#include "tests/surecore/pose_ate.h"

namespace sure::test {

struct SevenScenesData {
  std::vector<int> frame_ids;             // original frame numbers
  std::vector<Eigen::Isometry3d> gt;      // world_T_cam
  std::vector<std::vector<float>> depth;  // metres, 0 = invalid, w × h
  int w = 0, h = 0;
  sure::core::Pinhole K;
};

// Loads frames [0, n_frames) with the given frame step; pixels subsampled by pixel_step (K scaled to match).
inline bool LoadSevenScenes(const std::string& dir, int n_frames, int frame_step, int pixel_step,
                            SevenScenesData* out, std::string* error) {
  out->K = seven_scenes::kIntrinsics.Subsampled(pixel_step);
  for (int f = 0; f < n_frames; f += frame_step) {
    Eigen::Isometry3d T;
    const std::string pose = seven_scenes::FramePath(f, "pose.txt", dir);
    if (!seven_scenes::ReadPose(pose, &T)) {
      *error = pose + ": missing or not 16 numbers";
      return false;
    }
    std::vector<uint16_t> mm;
    const std::string depth = seven_scenes::FramePath(f, "depth.png", dir);
    if (!seven_scenes::ReadDepthMm(depth, pixel_step, &mm, &out->w, &out->h)) {
      *error = depth + ": not a readable 16-bit PNG";
      return false;
    }
    std::vector<float> d(mm.size());
    for (size_t i = 0; i < d.size(); ++i) d[i] = (mm[i] == 0 || mm[i] == 65535) ? 0.0f : mm[i] * 1e-3f;
    out->frame_ids.push_back(f);
    out->gt.push_back(T);
    out->depth.push_back(std::move(d));
  }
  return true;
}

struct SimOptions {
  unsigned seed = 42;
  double depth_noise = 0.01;   // relative, smooth per-frame error field (RMS)
  double white_noise = 0.002;  // relative, per pixel
  int depth_epoch = 40;        // frames over which the smooth error field moves to a new random one
  double outlier_fraction = 0.05;
  double outlier_sigma = 20.0;  // px
  double trans_noise = 0.002;   // m per axis per edge
  double rot_noise = 0.0;       // rad per axis per edge (0: relative rotations exact)
  double rot_drift = 0.0;       // rad per edge about a fixed axis (a gyro-like bias; 0: none)
  std::vector<std::pair<int, double>> drift = {
      {0, 1.0}, {175, 1.3}, {350, 0.8}, {525, 1.15}};  // from index: scale
  bool drift_depth = false;  // the depth follows the scale drift (a streaming model's own scale), else metric
  std::vector<int> bad_frames = {120, 300, 455, 610};
  double bad_offset = 0.03;           // m
  double window_scale = 1.8;          // unknown global scale g of the window model
  double window_trans_noise = 0.002;  // m (before g) per axis
  double window_depth_noise = 0.01;   // relative
};

struct SimulatedRun {
  std::vector<Eigen::Isometry3d> gt, raw, gn, gn_scale;
  double ate_raw = 0, ate_gn = 0, ate_scale = 0;  // Sim(3)-aligned ATE-RMSE [m], frame 0 excluded
  int gn_run = 0, gn_accepted = 0, windows = 0, windows_accepted = 0;
  std::unique_ptr<sure::core::Corrector> full;  // the corrector of the last stage (for further stages)
};

class StreamSimulator {
 public:
  StreamSimulator(const SevenScenesData& data, const SimOptions& opt) : data_(data), opt_(opt) {
    std::mt19937 rng(opt.seed);
    std::normal_distribution<double> n01(0.0, 1.0);
    std::uniform_real_distribution<double> u01(0.0, 1.0);
    const int n = static_cast<int>(data.gt.size());
    raw_.resize(n);
    depth_.resize(n);
    su_.resize(n);
    for (int i = 0; i < n; ++i) {
      if (i == 0) {
        raw_[0] = data.gt[0];
      } else {
        Eigen::Isometry3d e = data.gt[i - 1].inverse() * data.gt[i];
        e.translation() =
            DriftAt(i) * e.translation() + opt.trans_noise * Eigen::Vector3d(n01(rng), n01(rng), n01(rng));
        if (opt.rot_noise > 0 ||
            opt.rot_drift != 0) {  // (no draws otherwise: the other streams stay as they were)
          const Eigen::Vector3d w = opt.rot_noise * Eigen::Vector3d(n01(rng), n01(rng), n01(rng)) +
                                    opt.rot_drift * Eigen::Vector3d(0.2, 1.0, -0.1).normalized();
          e.linear() = e.linear() * sure::core::so3_exp(w);
        }
        chain_ = chain_ * e;
        raw_[i] = chain_;
      }
      if (i == 0) chain_ = raw_[0];
      // Depth: a smooth multiplicative error field (low-frequency waves, as a network's errors are smooth and
      // temporally consistent: the field drifts from one random field to the next every `depth_epoch`
      // frames), a little white noise, and outlier blocks (8×8 px, one wrong factor each) marked uncertain.
      const std::vector<float>& d = data.depth[i];
      const int w = data.w, h = data.h;
      const int e = i / opt.depth_epoch;
      const double a = static_cast<double>(i % opt.depth_epoch) / opt.depth_epoch;
      while (static_cast<int>(fields_.size()) < e + 2) {
        Field f;
        for (int k = 0; k < 3; ++k) {
          f.amp[k] = opt.depth_noise * n01(rng) / std::sqrt(1.5);
          f.fx[k] = 0.5 + 1.5 * u01(rng);
          f.fy[k] = 0.5 + 1.5 * u01(rng);
          f.ph[k] = 6.283185307179586 * u01(rng);
        }
        fields_.push_back(f);
      }
      depth_[i].resize(d.size());
      su_[i].assign(d.size(), 0.0f);  // log σ² = 0: σ = 1 px
      for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) {
          const double f = 1.0 + opt.white_noise * n01(rng) + (1 - a) * fields_[e].at(x, y, w, h) +
                           a * fields_[e + 1].at(x, y, w, h);
          const size_t p = static_cast<size_t>(y) * w + x;
          depth_[i][p] = static_cast<float>(d[p] * f);
        }
      const float big = static_cast<float>(std::log(opt.outlier_sigma * opt.outlier_sigma));
      const int blocks = static_cast<int>(opt.outlier_fraction * w * h / 64.0 + 0.5);
      for (int b = 0; b < blocks; ++b) {
        const int bx = static_cast<int>(u01(rng) * (w - 8)), by = static_cast<int>(u01(rng) * (h - 8));
        const float f = static_cast<float>(0.7 + 0.6 * u01(rng));
        for (int y = by; y < by + 8; ++y)
          for (int x = bx; x < bx + 8; ++x) {
            const size_t p = static_cast<size_t>(y) * w + x;
            depth_[i][p] = d[p] * f;
            su_[i][p] = big;
          }
      }
      for (size_t p = 0; p < d.size(); ++p)
        if (!(d[p] > 0)) depth_[i][p] = 0.0f;
      if (opt.drift_depth)
        for (float& z : depth_[i]) z *= static_cast<float>(DriftAt(i));
    }
    for (int b : opt.bad_frames)
      if (b > 0 && b < n) raw_[b].translation() += opt.bad_offset * Eigen::Vector3d(1, -1, 1).normalized();
    window_world_.linear() =
        Eigen::AngleAxisd(0.7, Eigen::Vector3d(0.3, 1, -0.2).normalized()).toRotationMatrix();
    window_world_.translation() = Eigen::Vector3d(3, -1, 2);
  }

  const std::vector<Eigen::Isometry3d>& raw() const { return raw_; }

  sure::core::FrameInput Frame(int i) const {
    return {raw_[i],
            data_.K,
            {depth_[i].data(), data_.w, data_.h, data_.w},
            {su_[i].data(), su_[i].data(), data_.w}};
  }

  // The window model's prediction for the requested keyframes; `storage` keeps the depth buffers alive.
  sure::core::WindowInput Window(const std::vector<int>& ids, unsigned seed,
                                 std::vector<std::vector<float>>* storage) const {
    std::mt19937 rng(seed);
    std::normal_distribution<double> n01(0.0, 1.0);
    sure::core::WindowInput w;
    storage->clear();
    const double g = opt_.window_scale;
    for (int id : ids) {
      Eigen::Isometry3d T = window_world_ * data_.gt[id];
      T.translation() =
          g * (T.translation() + opt_.window_trans_noise * Eigen::Vector3d(n01(rng), n01(rng), n01(rng)));
      w.frame_ids.push_back(id);
      w.world_T_cam.push_back(T);
      std::vector<float> d = data_.depth[id];
      for (float& z : d)
        z = z > 0 ? static_cast<float>(g * z * (1.0 + opt_.window_depth_noise * n01(rng))) : 0.0f;
      storage->push_back(std::move(d));
    }
    for (const auto& d : *storage) w.depth.push_back({d.data(), data_.w, data_.h, data_.w});
    return w;
  }

 private:
  struct Field {
    double amp[3], fx[3], fy[3], ph[3];
    double at(int x, int y, int w, int h) const {
      double v = 0;
      for (int k = 0; k < 3; ++k)
        v += amp[k] * std::sin(6.283185307179586 * (fx[k] * x / w + fy[k] * y / h) + ph[k]);
      return v;
    }
  };
  std::vector<Field> fields_;
  double DriftAt(int i) const {
    double s = 1.0;
    for (const auto& [from, v] : opt_.drift)
      if (i >= from) s = v;
    return s;
  }
  const SevenScenesData& data_;
  SimOptions opt_;
  Eigen::Isometry3d chain_ = Eigen::Isometry3d::Identity();
  std::vector<Eigen::Isometry3d> raw_;
  std::vector<std::vector<float>> depth_, su_;
  Eigen::Isometry3d window_world_ = Eigen::Isometry3d::Identity();
};

// Feeds frames [0, n) to `corr`: `prepare` (optional) completes each frame's input (e.g. a descriptor); the
// windows the corrector requests are delivered `window_delay` frames late (window seeds 1000, 1001, ...) and
// the rest drained at the end, as the official runner does. `on_frame` / `on_window` (optional) see the
// reports.
inline void FeedStream(const StreamSimulator& sim, int n, int window_delay, sure::core::Corrector* corr,
                       const std::function<void(int, sure::core::FrameInput*)>& prepare = {},
                       const std::function<void(const sure::core::FrameReport&)>& on_frame = {},
                       const std::function<void(const sure::core::WindowReport&)>& on_window = {}) {
  std::vector<std::pair<int, std::vector<int>>> pending;  // (deliver at frame, ids)
  std::vector<std::vector<float>> storage;
  unsigned wseed = 1000;
  auto deliver = [&](const std::vector<int>& ids) {
    const sure::core::WindowReport r = corr->AddWindow(sim.Window(ids, wseed++, &storage));
    if (on_window) on_window(r);
  };
  for (int i = 0; i < n; ++i) {
    sure::core::FrameInput in = sim.Frame(i);
    if (prepare) prepare(i, &in);
    const sure::core::FrameReport r = corr->AddFrame(in);
    if (on_frame) on_frame(r);
    if (r.keyframe.window_due) pending.emplace_back(i + window_delay, r.keyframe.window);
    for (auto it = pending.begin(); it != pending.end();) {
      if (it->first <= i) {
        deliver(it->second);
        it = pending.erase(it);
      } else {
        ++it;
      }
    }
  }
  for (const auto& p : pending) deliver(p.second);
}

// Feeds every frame to a Corrector with the given stages; windows are delivered `window_delay` frames late.
inline std::unique_ptr<sure::core::Corrector> RunCorrector(const StreamSimulator& sim, int n, bool gn,
                                                           bool scale, int window_delay,
                                                           SimulatedRun* stats) {
  sure::core::Config cfg;
  cfg.gn.pixel_stride = 1;
  cfg.corrector.refine_translation = gn;
  cfg.corrector.recalibrate_scale = scale;
  auto corr = std::make_unique<sure::core::Corrector>(cfg);
  FeedStream(
      sim, n, window_delay, corr.get(), {},
      [&](const sure::core::FrameReport& r) {
        stats->gn_run += r.gn_run;
        stats->gn_accepted += r.gn.accepted();
      },
      [&](const sure::core::WindowReport& r) {
        ++stats->windows;
        stats->windows_accepted += r.accepted;
      });
  return corr;
}

// The whole simulated pipeline: raw → + GN → + scale recalibration, with the ATE of each stage.
inline SimulatedRun RunSimulatedPipeline(const SevenScenesData& data, const SimOptions& opt = {}) {
  SimulatedRun run;
  const StreamSimulator sim(data, opt);
  const int n = static_cast<int>(data.gt.size());
  run.gt = data.gt;
  run.raw = sim.raw();
  SimulatedRun gn_stats;
  run.gn = RunCorrector(sim, n, true, false, 0, &gn_stats)->CorrectedPoses();
  run.gn_run = gn_stats.gn_run;
  run.gn_accepted = gn_stats.gn_accepted;
  run.full = RunCorrector(sim, n, true, true, 7, &run);
  run.gn_scale = run.full->CorrectedPoses();
  run.gn_run = gn_stats.gn_run;
  run.gn_accepted = gn_stats.gn_accepted;
  run.ate_raw = AteSim3(run.raw, run.gt, 1);
  run.ate_gn = AteSim3(run.gn, run.gt, 1);
  run.ate_scale = AteSim3(run.gn_scale, run.gt, 1);
  return run;
}

}  // namespace sure::test
