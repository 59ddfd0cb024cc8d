// suremap demo: the whole SURE-Map correction on a built-in procedural scene, no files needed. A ray-cast
// room (demo_scene.h) is watched by a simulated streaming model with realistic errors (demo_stream.h); the
// frames go through the same Pipeline as `run` and `correct` (surecore's Corrector: GN per edge, keyframes,
// window scale recalibration), keyframe-window predictions arrive a few frames after they are requested (as
// from the worker thread of `run`), and the ATE of each stage against the exact poses is printed.
#include <chrono>
#include <cstdio>
#include <deque>
#include <filesystem>
#include <string>

#include "apps/command.h"
#include "apps/suremap/cli_util.h"
#include "apps/suremap/demo_scene.h"
#include "apps/suremap/demo_stream.h"
#include "apps/suremap/outputs.h"
#include "apps/suremap/pipeline.h"
#include "apps/suremap/progress.h"
#include "apps/suremap/report_html.h"
#include "surecore/eval/eval_ate.h"

namespace sure::app {
namespace {

constexpr const char* kHelp =
    "usage: suremap demo [--out DIR] [options]\n"
    "  Runs the SURE-Map correction on a built-in procedural scene (a textured room with furniture and one\n"
    "  moving box, ray-cast with exact depth, poses and flow) whose simulated streaming predictions carry\n"
    "  segment-wise scale drift, translation noise and the moving object's leak, and prints the ATE "
    "(Sim(3),\n"
    "  frame 0 excluded) of the raw stream and of each correction stage. No model or data files needed.\n"
    "  --out DIR             output folder (default ./suremap-demo; a previous demo's output is replaced)\n"
    "  --overwrite           write into a non-empty folder that is not a previous demo's output\n"
    "  --frames N            frames of the camera loop (default 360)\n"
    "  --seed S              random seed of the simulated model errors (default 7)\n"
    "  --window-latency L    frames between a window request and its result (default 3)\n"
    "  --save-depth          also write depth/%06d.png (16-bit, mm)\n"
    "  --save-uncertainty    also write uncertainty/%06d.png (colour-mapped sigma)\n"
    "  --no-map              skip points.ply\n"
    "  --json                print one JSON object (ate_raw_sim3, ate_sim3, per-stage figures) on stdout\n"
    "  --quiet               no progress on stderr\n";

double Ate(const std::vector<Eigen::Isometry3d>& est, const std::vector<Eigen::Isometry3d>& gt) {
  // Sim(3), frame 0 excluded; 0 when too few poses (or degenerate), as before.
  const size_t n = std::min(est.size(), gt.size());
  if (n < 4) return 0.0;
  Eigen::Matrix3Xd a(3, n - 1), b(3, n - 1);
  for (size_t i = 1; i < n; ++i) a.col(i - 1) = est[i].translation(), b.col(i - 1) = gt[i].translation();
  core::AteResult r;
  if (!core::ComputeAtePositions(a, b, core::Alignment::kSim3, &r).ok()) return 0.0;
  return r.stats.rmse;
}

int RunDemo(int argc, char** argv) {
  cli::Args args(argc, argv);
  if (args.flag("help")) {
    std::fputs(kHelp, stdout);
    return 0;
  }
  const std::string out_dir = args.get("out", "./suremap-demo");
  const bool overwrite = args.flag("overwrite"), json = args.flag("json"), quiet = args.flag("quiet");
  const bool save_depth = args.flag("save-depth"), save_unc = args.flag("save-uncertainty"),
             no_map = args.flag("no-map");
  int frames = 0, seed = 0, latency = 0;
  if (!ParseInt(args.get("frames", "360"), 30, 100000, &frames))
    return UsageError("demo", "--frames must be an integer >= 30");
  if (!ParseInt(args.get("seed", "7"), 0, 1 << 30, &seed))
    return UsageError("demo", "--seed must be a non-negative integer");
  if (!ParseInt(args.get("window-latency", "3"), 0, 1000, &latency))
    return UsageError("demo", "--window-latency must be an integer >= 0");
  if (const std::string left = args.leftover(); !left.empty()) return UsageError("demo", left);

  // A previous demo's output may be replaced without --overwrite.
  const bool previous_demo = std::filesystem::exists(std::filesystem::path(out_dir) / "report.json") &&
                             ReportCommand(out_dir + "/report.json") == "demo";
  OutputDir out;
  if (Status st = out.Open(out_dir, overwrite || previous_demo); !st.ok())
    return UsageError("demo", st.message());

  const auto t0 = std::chrono::steady_clock::now();
  DemoSceneOptions so;
  so.frames = frames;
  const DemoScene scene(so);
  const DemoErrors err;
  DemoStream stream(scene, err, static_cast<uint32_t>(seed));
  PipelineOptions po;
  po.build_map = !no_map;
  Pipeline pipe(po);

  std::vector<Eigen::Isometry3d> gt;
  std::vector<double> stamps;
  struct Pending {
    std::vector<int> frames;
    int due;
  };
  std::deque<Pending> pending;
  Progress progress("demo", frames, quiet);
  ReportThumbnails thumbs;
  StreamFrame f;
  DemoView view;
  double correct_s = 0;
  for (int i = 0; i < frames; ++i) {
    stream.Next(&f, &view);
    gt.push_back(view.world_T_cam);
    stamps.push_back(i);
    const auto c0 = std::chrono::steady_clock::now();
    const core::FrameReport& rep = pipe.Push(f);
    thumbs.Offer(i, f);
    if (rep.keyframe.window_due) pending.push_back({rep.keyframe.window, i + latency});
    while (!pending.empty() && pending.front().due <= i) {
      pipe.AddWindow(
          stream.Window(pending.front().frames, "window_" + std::to_string(pending.front().frames.back())),
          i);
      pending.pop_front();
    }
    correct_s += std::chrono::duration<double>(std::chrono::steady_clock::now() - c0).count();
    if (save_depth)
      if (Status st = WriteDepthPng(out, i, f.w, f.h, f.depth); !st.ok()) return Fail("demo", st);
    if (save_unc)
      if (Status st = WriteUncertaintyPng(out, i, f.w, f.h, f.log_var_u, f.log_var_v); !st.ok())
        return Fail("demo", st);
    if (i % 50 == 49)
      if (Status st = WriteTrajectories(out, pipe, stamps); !st.ok()) return Fail("demo", st);
    progress.Update(i + 1);
  }
  for (; !pending.empty(); pending.pop_front())  // the end of the stream drains the windows still running
    pipe.AddWindow(
        stream.Window(pending.front().frames, "window_" + std::to_string(pending.front().frames.back())),
        frames - 1);
  progress.Finish();

  const double ate_raw = Ate(pipe.Trajectory(Stage::raw), gt), ate_gn = Ate(pipe.Trajectory(Stage::gn), gt),
               ate_scale = Ate(pipe.Trajectory(Stage::scale), gt),
               ate_full = Ate(pipe.Trajectory(Stage::full), gt);
  if (Status st = WriteTrajectories(out, pipe, stamps); !st.ok()) return Fail("demo", st);
  if (!no_map)
    if (Status st = WritePointCloud(out, pipe); !st.ok()) return Fail("demo", st);
  if (Status st = WriteTum(out, "trajectory_gt.tum", stamps, gt); !st.ok()) return Fail("demo", st);
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();

  const std::string stages = Json()
                                 .num("raw", ate_raw)
                                 .num("gn_only", ate_gn)
                                 .num("scale_only", ate_scale)
                                 .num("full", ate_full)
                                 .done();
  const std::string body = Json()
                               .str("command", "demo")
                               .str("version", SURE_VERSION)
                               .integer("frames", frames)
                               .integer("width", so.width)
                               .integer("height", so.height)
                               .integer("seed", seed)
                               .str("uncertainty_source", "simulated (log(1 + |flow error|^2) + depth edges)")
                               .num("ate_raw_sim3", ate_raw)
                               .num("ate_gn_sim3", ate_gn)
                               .num("ate_scale_sim3", ate_scale)
                               .num("ate_sim3", ate_full)
                               .num("ate_reduction", ate_raw > 0 ? 1.0 - ate_full / ate_raw : 0.0)
                               .raw("ate_stages_sim3", stages)
                               .integer("scale_anchors", pipe.scale_anchors())
                               .integer("gn_edges_accepted", pipe.gn_edges_accepted())
                               .integer("loops", 0)
                               .raw("pipeline", PipelineJson(pipe))
                               .num("seconds", secs)
                               .num("correction_ms_per_frame", 1e3 * correct_s / frames)
                               .integer("peak_rss_bytes", PeakRssBytes())
                               .done();
  if (Status st = out.Write("report.json", body + "\n"); !st.ok()) return Fail("demo", st);
  HtmlReportInput html{
      "demo",
      {{"scene", "procedural room, " + std::to_string(so.width) + "x" + std::to_string(so.height)},
       {"seed", std::to_string(seed)},
       {"uncertainty", "simulated"}},
      stamps,
      {},
      {{"raw", ate_raw}, {"+ GN only", ate_gn}, {"+ scale only", ate_scale}, {"full", ate_full}},
      &thumbs};
  for (int i = 0; i < frames; ++i) html.gt.emplace_back(i, gt[i]);
  if (Status st = WriteReportHtml(out, pipe, html); !st.ok()) return Fail("demo", st);
  if (json) {
    std::printf("%s\n", body.c_str());
    return 0;
  }
  std::printf("SURE-Map demo: %d frames of a procedural room (%dx%d), simulated streaming model, %.1f s\n",
              frames, so.width, so.height, secs);
  std::printf("  ATE-RMSE (Sim(3), frame 0 excluded) against the exact poses:\n");
  std::printf("    raw stream                         %.4f m\n", ate_raw);
  std::printf("    + uncertainty-weighted GN only     %.4f m  (%d of %d edges accepted, mu = %.2f)\n", ate_gn,
              pipe.gn_edges_accepted(), pipe.gn_edges_run(), po.cfg.gn.mu());
  std::printf("    + window scale recalibration only  %.4f m  (%d anchors from %zu windows)\n", ate_scale,
              pipe.scale_anchors(), pipe.windows().size());
  std::printf("    full SURE-Map                      %.4f m  (%.0f %% lower than raw)\n", ate_full,
              ate_raw > 0 ? 100.0 * (1.0 - ate_full / ate_raw) : 0.0);
  std::printf("  correction cost %.2f ms/frame; outputs in %s\n", 1e3 * correct_s / frames, out_dir.c_str());
  std::printf("  report: %s\n", out.Path("report.html").c_str());
  return 0;
}

const cli::Command kCmd{
    "demo", "SURE-Map on a built-in procedural scene: ATE raw vs corrected (no files needed)", RunDemo};

}  // namespace
}  // namespace sure::app
