// suremap bench surecore: the per-frame and per-window costs of the self-correction on the backbone's real
// shapes (518×294 frames, 20-keyframe windows, 1000-frame trajectories), single-threaded, on synthetic data
// (a camera inside a box room, exact depths, σ maps with 5 % uncertain pixels). Needs no weight files.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <functional>
#include <random>
#include <string>
#include <vector>

#include "apps/command.h"
#include "surecore/config.h"
#include "surecore/corrector.h"
#include "surecore/filtering.h"
#include "surecore/pose_graph.h"
#include "surecore/scale_recalibration.h"
#include "surecore/translation_gn.h"

namespace {
using namespace sure::core;

struct Timing {
  double min_ms, median_ms, max_ms;
};

Timing TimeIt(const std::function<void()>& fn, int reps) {
  fn();  // warm-up (sizes the workspaces)
  std::vector<double> t;
  for (int r = 0; r < reps; ++r) {
    const auto t0 = std::chrono::steady_clock::now();
    fn();
    t.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
  }
  std::sort(t.begin(), t.end());
  return {t.front(), t[t.size() / 2], t.back()};
}

void Print(const char* what, const Timing& t, double target_ms) {
  std::printf("  %-46s min %8.3f  median %8.3f  max %8.3f ms", what, t.min_ms, t.median_ms, t.max_ms);
  if (target_ms > 0)
    std::printf("   (target %.0f ms: %s)", target_ms, t.median_ms <= target_ms ? "met" : "MISSED");
  std::printf("\n");
}

// z-depth of a camera inside the box [-2,2]×[-1.5,1.5]×[-1,4].
std::vector<float> RenderRoom(const Eigen::Isometry3d& world_T_cam, const Pinhole& K, int w, int h) {
  const Eigen::Vector3d lo(-2, -1.5, -1), hi(2, 1.5, 4);
  std::vector<float> out(static_cast<size_t>(w) * h);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const Eigen::Vector3d d = world_T_cam.linear() * K.Unproject(x, y, 1.0);
      const Eigen::Vector3d o = world_T_cam.translation();
      double best = 1e30;
      for (int k = 0; k < 3; ++k)
        if (std::abs(d[k]) > 1e-12) {
          const double lam = ((d[k] > 0 ? hi[k] : lo[k]) - o[k]) / d[k];
          if (lam > 0 && lam < best) best = lam;
        }
      out[static_cast<size_t>(y) * w + x] = static_cast<float>(best);
    }
  return out;
}

Eigen::Isometry3d Pose(double yaw, const Eigen::Vector3d& t) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitY()).toRotationMatrix() *
               Eigen::AngleAxisd(-0.3, Eigen::Vector3d::UnitX()).toRotationMatrix();
  T.translation() = t;
  return T;
}

constexpr int W = 518, H = 294, kFrames = 1000;

// Per frame: GN + filtering on a rendered room pair with a small translation error.
void BenchFrame(const Config& cfg, const Pinhole& K, int reps) {
  const Eigen::Isometry3d world_T_prev = Pose(0.4, {0.1, 0.0, 0.2});
  const Eigen::Isometry3d world_T_cur = Pose(0.42, {0.11, -0.003, 0.21});
  std::vector<float> cur = RenderRoom(world_T_cur, K, W, H), prev = RenderRoom(world_T_prev, K, W, H);
  std::vector<float> su(cur.size(), 0.0f), sv(cur.size(), 0.0f);
  std::mt19937 rng(1);
  std::uniform_real_distribution<float> u01(0, 1);
  for (size_t i = 0; i < cur.size(); ++i)
    if (u01(rng) < 0.05f) su[i] = sv[i] = std::log(400.0f);
  Eigen::Isometry3d prev_T_cur = world_T_prev.inverse() * world_T_cur;
  prev_T_cur.translation() += Eigen::Vector3d(0.004, -0.002, 0.003);
  const DepthMap dc{cur.data(), W, H, W}, dp{prev.data(), W, H, W};
  const SigmaMap sm{su.data(), sv.data(), W};
  GNWorkspace gn_ws;
  FilterWorkspace f_ws;
  std::vector<Eigen::Vector3f> pts;
  GNSummary gs;
  const Timing t_gn =
      TimeIt([&] { gs = SolveTranslationGN(dc, sm, K, dp, K, prev_T_cur, cfg.gn, &gn_ws); }, reps);
  const Timing t_f = TimeIt([&] { (void)FilterPoints(dc, sm, K, cfg.filter, &f_ws, &pts); }, reps);
  const Timing t_both = TimeIt(
      [&] {
        gs = SolveTranslationGN(dc, sm, K, dp, K, prev_T_cur, cfg.gn, &gn_ws);
        (void)FilterPoints(dc, sm, K, cfg.filter, &f_ws, &pts);
      },
      reps);
  std::printf("per frame (GN: %d iterations, %d valid pixels, %s; filtering keeps %zu points)\n",
              gs.iterations, gs.valid_last, gs.reason, pts.size());
  Print("GN translation refinement", t_gn, 0);
  Print("dense-point filtering (drop 10 %, stride 5)", t_f, 0);
  Print("GN + filtering", t_both, 15);
}

struct WindowTimings {
  Timing scale, scale4, apply;
};

// Per window: η, φ, anchor (every pixel and stride 4); applying the factors to 1000 frames, whose poses
// (*poses) the PGO benchmark then uses.
WindowTimings BenchWindow(const Config& cfg, const Pinhole& K, int reps,
                          std::vector<Eigen::Isometry3d>* poses_out) {
  const int n_frames = kFrames;
  const int n_kf = cfg.keyframes.window_size;
  std::vector<std::vector<float>> stream_d(n_kf), window_d(n_kf);
  std::vector<DepthMap> sd(n_kf), wd(n_kf);
  std::vector<Eigen::Vector3d> sc(n_kf), wc(n_kf);
  for (int k = 0; k < n_kf; ++k) {
    const Eigen::Isometry3d T = Pose(0.3 + 0.02 * k, {0.02 * k, 0.0, 0.03 * k});
    stream_d[k] = RenderRoom(T, K, W, H);
    window_d[k] = stream_d[k];
    for (float& z : window_d[k]) z *= 1.7f;
    sd[k] = {stream_d[k].data(), W, H, W};
    wd[k] = {window_d[k].data(), W, H, W};
    sc[k] = 1.2 * T.translation();
    wc[k] = 1.7 * T.translation();
  }
  ScaleWorkspace s_ws;
  InverseDepthFit fit;
  std::vector<Eigen::Vector3d> wcs(n_kf);
  auto window_step = [&](const ScaleConfig& sc_cfg) {
    fit = FitInverseDepthScale(sd.data(), wd.data(), n_kf, sc_cfg, &s_ws);
    for (int k = 0; k < n_kf; ++k) wcs[k] = wc[k] / fit.scale;
    (void)SegmentScaleCue(wcs.data(), sc.data(), n_kf, sc_cfg);
  };
  const Timing t_win = TimeIt([&] { window_step(cfg.scale); }, reps);
  ScaleConfig strided = cfg.scale;
  strided.sample_stride = 4;
  const Timing t_win4 = TimeIt([&] { window_step(strided); }, reps);
  std::vector<ScaleAnchor> anchors;
  for (int a = 0; a < 19; ++a) anchors.push_back({47.5 + 50.0 * a, std::log(1.0 + 0.01 * (a % 5))});
  std::vector<Eigen::Isometry3d> edges(n_frames), poses(n_frames);
  for (int i = 0; i < n_frames; ++i) edges[i] = Pose(0.001 * i, {0.01, 0.0, 0.005});
  std::vector<double> factors;
  const Timing t_apply = TimeIt(
      [&] {
        EdgeScaleFactors(anchors, n_frames, &factors);
        poses[0] = edges[0];
        for (int i = 1; i < n_frames; ++i) {
          Eigen::Isometry3d e = edges[i];
          e.translation() *= factors[i];
          poses[i] = poses[i - 1] * e;
        }
      },
      reps);
  std::printf("per window (eta over %d keyframes = %d pixels at stride 1, eta = %.4f)\n", n_kf, n_kf * W * H,
              fit.scale);
  Print("window scale step, every pixel (authors)", t_win, 0);
  Print("window scale step, pixel stride 4", t_win4, 0);
  Print("factors + re-chain, 1000 frames", t_apply, 0);

  *poses_out = poses;
  return {t_win, t_win4, t_apply};
}

// Sim(3) PGO over 1000 frames: sequential edges and 9 loop edges.
Timing BenchPgo(const Config& cfg, const std::vector<Eigen::Isometry3d>& poses, int reps) {
  const int n_frames = kFrames;
  PgoSummary ps;
  const Timing t_pgo = TimeIt(
      [&] {
        PoseGraph g;
        for (int i = 0; i < n_frames; ++i) g.AddNode(Sim3(poses[i]));
        for (int i = 1; i < n_frames; ++i) g.AddEdgeFromCurrent(i - 1, i, IsotropicInformation(1.0));
        for (int i = 100; i < n_frames;
             i += 100) {  // loops back to frame i − 100 with a 2 % scale / 1 cm error
          PoseGraphEdge e;
          e.i = i - 100;
          e.j = i;
          const Sim3 rel = Sim3(poses[i - 100]).inverse() * Sim3(poses[i]);
          e.i_T_j = Sim3(rel.R, rel.t + Eigen::Vector3d(0.01, 0, 0), 1.02);
          e.information = IsotropicInformation(10.0);
          g.AddEdge(e);
        }
        ps = g.Optimize(cfg.loop.pgo);
      },
      reps);
  std::printf("PGO (%d nodes, %d loop edges: %s after %d iterations)\n", n_frames, 9, ToString(ps.status),
              ps.iterations);
  Print("Sim(3) PGO, 1000 frames", t_pgo, 0);
  return t_pgo;
}

int RunBenchSurecore(int argc, char** argv) {
  sure::cli::Args args(argc, argv);
  if (args.flag("help")) {
    std::printf(
        "usage: suremap bench surecore [--reps N]\n"
        "  Times, on one thread: GN (3 iterations) + dense-point filtering for one 518x294 frame; the "
        "window\n"
        "  scale step (eta over 20 keyframes, phi, anchor) and applying the factors to 1000 frames; Sim(3) "
        "PGO\n"
        "  over 1000 frames with loop edges. Prints min/median/max over N runs (default 20).\n");
    return 0;
  }
  const int reps = std::max(3, std::atoi(args.get("reps", "20").c_str()));
  if (const std::string e = args.leftover(); !e.empty()) {
    std::fprintf(stderr, "suremap bench surecore: %s\n", e.c_str());
    return 2;
  }
  const Config cfg;
  const Pinhole K{300.0, 300.0, W / 2.0, H / 2.0};
  std::printf("suremap bench surecore: 1 thread, %dx%d frames, %d runs\n", W, H, reps);

  BenchFrame(cfg, K, reps);
  std::vector<Eigen::Isometry3d> poses;
  const WindowTimings tw = BenchWindow(cfg, K, reps, &poses);
  const Timing t_win = tw.scale, t_win4 = tw.scale4, t_apply = tw.apply;
  const Timing t_pgo = BenchPgo(cfg, poses, reps);
  const Timing t_sum{t_win.min_ms + t_apply.min_ms + t_pgo.min_ms,
                     t_win.median_ms + t_apply.median_ms + t_pgo.median_ms,
                     t_win.max_ms + t_apply.max_ms + t_pgo.max_ms};
  Print("scale step (every pixel) + apply + PGO", t_sum, 50);
  const Timing t_sum4{t_win4.min_ms + t_apply.min_ms + t_pgo.min_ms,
                      t_win4.median_ms + t_apply.median_ms + t_pgo.median_ms,
                      t_win4.max_ms + t_apply.max_ms + t_pgo.max_ms};
  Print("scale step (stride 4) + apply + PGO", t_sum4, 50);
  return 0;
}

const sure::cli::Command kCmd{
    "bench surecore", "timings of GN + filtering per frame, the window scale step and PGO over 1000 frames",
    RunBenchSurecore};

}  // namespace
