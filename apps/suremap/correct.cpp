// suremap correct: the SURE-Map correction of predictions exported by any model (predictions_io.h layout),
// frame by frame as if they were streaming, with the keyframe-window predictions applied when their last
// frame has been streamed.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <string>

#include "apps/command.h"
#include "apps/suremap/cli_util.h"
#include "apps/suremap/outputs.h"
#include "apps/suremap/pipeline.h"
#include "apps/suremap/predictions_io.h"
#include "apps/suremap/progress.h"
#include "apps/suremap/report_html.h"
#include "runtime/json.h"
#include "surecore/loop_closure.h"

namespace sure::app {
namespace {

constexpr const char* kHelp =
    "usage: suremap correct --predictions DIR --out OUT [options]\n"
    "  Applies the SURE-Map correction (uncertainty-weighted GN per edge, keyframe-window scale\n"
    "  recalibration, optional loop closure) to predictions exported by any model. DIR layout (see README):\n"
    "    meta.json {\"width\",\"height\",\"fx\",\"fy\",\"cx\",\"cy\",\"depth_scale\"}, [intrinsics.txt],\n"
    "    poses.tum (stamp = frame index), depth/%06d.png|pfm, [images/%06d.jpg|png],\n"
    "    [sigma/%06d_u.pfm, %06d_v.pfm], [windows/<name>/poses.tum + depth/], [descriptors/%06d.bin]\n"
    "  Outputs: OUT/trajectory.tum, trajectory.kitti, trajectory_raw.tum, points.ply, report.json.\n"
    "  --gt FILE             TUM ground truth (stamps = frame indices): ATE (Sim(3), frame 0 excluded) per "
    "stage\n"
    "  --overwrite           write into a non-empty OUT\n"
    "  --save-depth          also write OUT/depth/%06d.png (16-bit, mm)\n"
    "  --save-uncertainty    also write OUT/uncertainty/%06d.png (needs DIR/sigma)\n"
    "  --no-map              skip points.ply\n"
    "  --no-gn               disable the translation refinement (stage off)\n"
    "  --no-scale            disable keyframes / window scale recalibration (stage off)\n"
    "  --hessian-check       gate GN with the Hessian check and fuse with mu = 0.2 (official KITTI setting)\n"
    "  --scale-damping D     applied scale phi^D (default 0.8; 0.5 for VBR-like data)\n"
    "  --drop-fraction F     map: drop the least confident fraction of valid pixels (default 0.10)\n"
    "  --loop-closure        online loop closure: retrieval at every fixed keyframe over DIR/descriptors\n"
    "                        (float32 .bin) or, without them, colour histograms of DIR/images; candidates\n"
    "                        verified by ICP on the stored keyframe depths; accepted loops -> Sim(3) PGO\n"
    "  --loop-min-similarity S  retrieval threshold (cosine, default 0.85)\n"
    "  --loop-min-gap N      a loop joins frames more than N stream positions apart (default 30)\n"
    "  --json                print one JSON object on stdout (frames, ate_raw_sim3, ate_sim3, "
    "scale_anchors,\n"
    "                        gn_edges_accepted, loops, ...)\n"
    "  --quiet               no progress on stderr\n";

int RunCorrect(int argc, char** argv) {
  cli::Args args(argc, argv);
  if (args.flag("help")) {
    std::fputs(kHelp, stdout);
    return 0;
  }
  const std::string dir = args.get("predictions"), out_dir = args.get("out"), gt_path = args.get("gt");
  const bool overwrite = args.flag("overwrite"), json = args.flag("json"), quiet = args.flag("quiet");
  const bool save_depth = args.flag("save-depth"), save_unc = args.flag("save-uncertainty"),
             no_map = args.flag("no-map"), no_gn = args.flag("no-gn"), no_scale = args.flag("no-scale"),
             hessian = args.flag("hessian-check"), loop_closure = args.flag("loop-closure");
  PipelineOptions po;
  if (!ParseDouble(args.get("scale-damping", "0.8"), 0.0, 1.0, &po.cfg.scale.damping))
    return UsageError("correct", "--scale-damping must be a number in [0, 1]");
  if (!ParseDouble(args.get("drop-fraction", "0.10"), 0.0, 0.99, &po.cfg.filter.drop_fraction))
    return UsageError("correct", "--drop-fraction must be a number in [0, 0.99]");
  if (!ParseDouble(args.get("loop-min-similarity", "0.85"), -1.0, 1.0, &po.cfg.loop.retrieval.min_similarity))
    return UsageError("correct", "--loop-min-similarity must be a number in [-1, 1]");
  if (!ParseInt(args.get("loop-min-gap", "30"), 1, 1 << 20, &po.cfg.loop.retrieval.min_gap))
    return UsageError("correct", "--loop-min-gap must be an integer >= 1");
  if (const std::string left = args.leftover(); !left.empty()) return UsageError("correct", left);
  if (dir.empty() || out_dir.empty())
    return UsageError("correct", "--predictions and --out are required (see --help)");
  po.build_map = !no_map;
  po.cfg.gn.hessian_check = hessian;
  po.cfg.corrector.refine_translation = !no_gn;
  po.cfg.corrector.recalibrate_scale = !no_scale;
  po.cfg.filter.max_depth = 80.0;  // the map keeps what the correction treats as valid

  // Everything is read and checked before anything is written.
  PredictionsDir pred;
  if (Status st = OpenPredictions(dir, &pred); !st.ok()) return BadInput("correct", st);
  if (loop_closure && !pred.has_descriptors() && !pred.has_images())
    return UsageError("correct", "--loop-closure needs " + dir + "/descriptors/%06d.bin or " + dir +
                                     "/images/ (retrieval descriptors)");
  po.cfg.loop.enabled = loop_closure;
  const char* loop_source = !loop_closure            ? "off"
                            : pred.has_descriptors() ? "descriptors (DIR/descriptors), ICP verification"
                                                     : "colour histograms of DIR/images, ICP verification";
  if (save_unc && !pred.has_sigma())
    return UsageError("correct", "--save-uncertainty needs " + dir + "/sigma (log-variance maps)");
  core::Trajectory gt;
  if (!gt_path.empty())
    if (Status st = FromCore(core::ReadTumTrajectory(gt_path, &gt)); !st.ok()) return BadInput("correct", st);
  if (Status st = ValidatePredictions(pred); !st.ok()) return BadInput("correct", st);
  OutputDir out;
  if (Status st = out.Open(out_dir, overwrite); !st.ok()) return UsageError("correct", st.message());

  const int n = static_cast<int>(pred.frames.size());
  std::vector<double> stamps(pred.frames.begin(), pred.frames.end());
  Pipeline pipe(po);
  Progress progress("correct", n, quiet);
  ReportThumbnails thumbs;
  size_t next_window = 0;
  StreamFrame f;
  WindowPrediction w;
  double load_s = 0, correct_s = 0;
  const auto t0 = std::chrono::steady_clock::now();
  for (int k = 0; k < n; ++k) {
    const auto l0 = std::chrono::steady_clock::now();
    if (Status st = LoadFrame(pred, k, &f); !st.ok()) return BadInput("correct", st);
    const auto c0 = std::chrono::steady_clock::now();
    if (!loop_closure) {
      f.descriptor.clear();
    } else if (!pred.has_descriptors() && k % po.cfg.keyframes.regular_interval == 0) {
      // Model-free retrieval: only fixed keyframes are queries / matches, so only they need a descriptor.
      const Eigen::VectorXf d = core::ColorHistogramDescriptor(f.rgb.data(), f.w, f.h);
      f.descriptor.assign(d.data(), d.data() + d.size());
    }
    pipe.Push(f);
    thumbs.Offer(k, f);
    // Windows whose last frame is this one (or earlier: a window ending at a skipped frame).
    for (; next_window < pred.windows.size() && pred.windows[next_window].frames.back() <= pred.frames[k];
         ++next_window) {
      if (Status st = LoadWindow(pred, pred.windows[next_window], &w); !st.ok())
        return BadInput("correct", st);
      w.stream_depth.resize(w.frames.size());
      for (size_t j = 0; j < w.frames.size(); ++j) {  // global frame index -> stream position
        const int pos = static_cast<int>(
            std::lower_bound(pred.frames.begin(), pred.frames.end(), w.frames[j]) - pred.frames.begin());
        w.frames[j] = pos;
        // The stream depth of every window frame, so windows chosen by another system pair with the stream
        // even where this corrector kept no keyframe depth.
        if (Status st = LoadDepth(pred.depth_files[pos], pred.meta, &w.stream_depth[j]); !st.ok())
          return BadInput("correct", st);
      }
      pipe.AddWindow(w, k);
    }
    const auto c1 = std::chrono::steady_clock::now();
    load_s += std::chrono::duration<double>(c0 - l0).count();
    correct_s += std::chrono::duration<double>(c1 - c0).count();
    if (save_depth)
      if (Status st = WriteDepthPng(out, pred.frames[k], f.w, f.h, f.depth); !st.ok())
        return Fail("correct", st);
    if (save_unc)
      if (Status st = WriteUncertaintyPng(out, pred.frames[k], f.w, f.h, f.log_var_u, f.log_var_v); !st.ok())
        return Fail("correct", st);
    if (k % 100 == 99)
      if (Status st = WriteTrajectories(out, pipe, stamps); !st.ok()) return Fail("correct", st);
    progress.Update(k + 1);
  }
  progress.Finish();
  if (Status st = WriteTrajectories(out, pipe, stamps); !st.ok()) return Fail("correct", st);
  if (!no_map)
    if (Status st = WritePointCloud(out, pipe); !st.ok()) return Fail("correct", st);
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();

  Json j;
  j.str("command", "correct").str("version", SURE_VERSION).str("predictions", dir).integer("frames", n);
  j.str("uncertainty_source", pred.has_sigma() ? "predictions (sigma/*.pfm)" : "none (unit weights)");
  j.integer("windows_given", static_cast<int>(pred.windows.size()));
  j.integer("scale_anchors", pipe.scale_anchors()).integer("gn_edges_accepted", pipe.gn_edges_accepted());
  j.integer("gn_edges_run", pipe.gn_edges_run()).integer("loops", pipe.loops_accepted());
  j.str("loop_closure", loop_source).integer("loop_candidates", static_cast<int>(pipe.loops().size()));
  j.raw("loop_list", LoopListJson(pipe, stamps));
  HtmlReportInput html{"correct", {{"predictions", dir}, {"loop closure", loop_source}}, stamps, {}, {},
                       &thumbs};
  if (!gt.poses.empty()) {
    const double first = pred.frames.size() > 1 ? stamps[1] : stamps[0];  // frame 0 excluded
    auto ate = [&](Stage s) { return AteSim3(stamps, pipe.Trajectory(s), gt, first); };
    const StageAte raw = ate(Stage::raw), gn = ate(Stage::gn), sc = ate(Stage::scale),
                   full = ate(Stage::full);
    if (!full.ok)
      return BadInput("correct",
                      Status::Error("--gt " + gt_path + ": fewer than 3 poses match the frame indices"));
    j.num("ate_raw_sim3", raw.rmse)
        .num("ate_gn_sim3", gn.rmse)
        .num("ate_scale_sim3", sc.rmse)
        .num("ate_sim3", full.rmse);
    j.integer("ate_pairs", full.pairs);
    html.gt = MatchGroundTruth(stamps, gt);
    html.ate = {{"raw", raw.rmse}, {"+ GN only", gn.rmse}, {"+ scale only", sc.rmse}, {"full", full.rmse}};
    j.raw("ate_stages_sim3", Json()
                                 .num("raw", raw.rmse)
                                 .num("gn_only", gn.rmse)
                                 .num("scale_only", sc.rmse)
                                 .num("full", full.rmse)
                                 .done());
  }
  j.raw("pipeline", PipelineJson(pipe));
  j.num("seconds", secs).num("load_ms_per_frame", 1e3 * load_s / std::max(1, n));
  j.num("correction_ms_per_frame", 1e3 * correct_s / std::max(1, n))
      .integer("peak_rss_bytes", PeakRssBytes());
  const std::string body = j.done();
  if (Status st = out.Write("report.json", body + "\n"); !st.ok()) return Fail("correct", st);
  if (Status st = WriteReportHtml(out, pipe, html); !st.ok()) return Fail("correct", st);
  if (json) {
    std::printf("%s\n", body.c_str());
    return 0;
  }
  std::printf(
      "corrected %d frames in %.1f s: %d of %d GN edges accepted, %d scale anchors from %zu windows\n", n,
      secs, pipe.gn_edges_accepted(), pipe.gn_edges_run(), pipe.scale_anchors(), pred.windows.size());
  if (loop_closure)
    std::printf("  loop closure (%s): %d of %zu candidates accepted\n", loop_source, pipe.loops_accepted(),
                pipe.loops().size());
  if (!gt.poses.empty()) {
    const JsonValue* v = nullptr;
    JsonValue root;
    if (json_parse(body, &root).ok()) v = root.find("ate_stages_sim3");
    if (v)
      for (const auto& [name, x] : v->members())
        std::printf("  ATE-RMSE (Sim(3)) %-10s %.4f m\n", name.c_str(), x.as_double());
  }
  std::printf("outputs in %s\n", out_dir.c_str());
  return 0;
}

const cli::Command kCmd{"correct", "apply the SURE-Map correction to exported predictions (DIR layout)",
                        RunCorrect};

}  // namespace
}  // namespace sure::app
