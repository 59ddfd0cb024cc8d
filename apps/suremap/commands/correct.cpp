// suremap correct: the SURE-Map correction of predictions exported by any model (predictions_io.h layout),
// frame by frame as if they were streaming, with the keyframe-window predictions applied when their last
// frame has been streamed.
#include <cstdio>
#include <string>

#include "apps/command.h"
#include "apps/suremap/common/cli_util.h"
#include "apps/suremap/online/runner.h"
#include "apps/suremap/sources/source_predictions.h"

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
    "  --uncertainty S       sigma source: predictions (DIR/sigma, else unit weights; default) or\n"
    "                        consistency (depth-reprojection residuals between consecutive frames)\n"
    "  --save-uncertainty    also write OUT/uncertainty/%06d.png (needs DIR/sigma or --uncertainty "
    "consistency)\n"
    "  --no-map              skip points.ply\n"
    "  --no-gn               disable the translation refinement (stage off)\n"
    "  --no-scale            disable keyframes / window scale recalibration (stage off)\n"
    "  --hessian-check       gate GN with the Hessian check and fuse with mu = 0.2 (official KITTI setting)\n"
    "  --scale-damping D     applied scale phi^D (default 0.8; 0.5 for VBR-like data)\n"
    "  --drop-fraction F     map: drop the least confident fraction of valid pixels (default 0.10)\n"
    "  --loop-closure        online loop closure: retrieval at every fixed keyframe over DIR/descriptors\n"
    "                        (float32 .bin) or, without them, binary words of DIR/images (ORB); candidates\n"
    "                        verified by ICP on the stored keyframe depths; accepted loops -> Sim(3) PGO\n"
    "  --loop-min-similarity S  retrieval threshold (cosine, default 0.85)\n"
    "  --loop-min-gap N      a loop joins frames more than N stream positions apart (default 0: one\n"
    "                        keyframe-window stride, 10 x 5 positions)\n"
    "  --json                print one JSON object on stdout (frames, ate_raw_sim3, ate_sim3, "
    "scale_anchors,\n"
    "                        gn_edges_accepted, loops, ...)\n"
    "  --quiet               no progress on stderr\n"
    "  --max-pixels N        refuse images and maps above N pixels, from their header (default 50000000)\n";

int RunCorrect(int argc, char** argv) {
  cli::Args args(argc, argv);
  if (args.flag("help")) {
    std::fputs(kHelp, stdout);
    return 0;
  }
  const std::string dir = args.get("predictions"), out_dir = args.get("out"), gt_path = args.get("gt");
  const bool overwrite = args.flag("overwrite"), json = args.flag("json");
  const std::string unc = args.get("uncertainty", "predictions");
  RunnerOptions ro;
  ro.command = "correct";
  ro.checkpoint_every = 100;
  ReadOutputFlags(args, &ro);
  core::Config& cfg = ro.pipeline.cfg;
  cfg.gn.hessian_check = args.flag("hessian-check");
  cfg.corrector.refine_translation = !args.flag("no-gn");
  cfg.corrector.recalibrate_scale = !args.flag("no-scale");
  cfg.loop.enabled = args.flag("loop-closure");
  if (!ParseDouble(args.get("scale-damping", "0.8"), 0.0, 1.0, &cfg.scale.damping))
    return UsageError("correct", "--scale-damping must be a number in [0, 1]");
  if (!ParseDouble(args.get("drop-fraction", "0.10"), 0.0, 0.99, &cfg.filter.drop_fraction))
    return UsageError("correct", "--drop-fraction must be a number in [0, 0.99]");
  if (const std::string bad = ReadLoopRetrievalFlags(args, &cfg.loop.retrieval); !bad.empty())
    return UsageError("correct", bad);
  if (unc != "predictions" && unc != "consistency")
    return UsageError("correct", "--uncertainty must be predictions or consistency");
  const bool consistency = unc == "consistency";
  if (!ReadMaxPixels(args)) return UsageError("correct", "--max-pixels must be a positive integer");
  if (const std::string left = args.leftover(); !left.empty()) return UsageError("correct", left);
  if (dir.empty() || out_dir.empty())
    return UsageError("correct", "--predictions and --out are required (see --help)");
  cfg.filter.max_depth = 80.0;  // the map keeps what the correction treats as valid

  // Everything is read and checked before anything is written.
  PredictionsDir pred;
  if (Status st = OpenPredictions(dir, &pred); !st.ok()) return BadInput("correct", st);
  if (cfg.loop.enabled && !pred.has_descriptors() && !pred.has_images())
    return UsageError("correct", "--loop-closure needs " + dir + "/descriptors/%06d.bin or " + dir +
                                     "/images/ (retrieval descriptors)");
  ro.loop_closure = !cfg.loop.enabled        ? "off"
                    : pred.has_descriptors() ? "descriptors (DIR/descriptors), ICP verification"
                                             : "bag of binary words over DIR/images, ICP verification";
  cfg.loop.retrieval.bag_of_words = !pred.has_descriptors();  // the model's descriptors when it gives them
  if (ro.save_uncertainty && !pred.has_sigma() && !consistency)
    return UsageError("correct", "--save-uncertainty needs " + dir + "/sigma (log-variance maps)");
  core::Trajectory gt;
  if (!gt_path.empty()) {
    if (Status st = core::ReadTumTrajectory(gt_path, &gt); !st.ok()) return BadInput("correct", st);
    const std::vector<double> stamps(pred.frames.begin(), pred.frames.end());  // the frame indices
    if (Status st = CheckGroundTruth(gt, stamps, "--gt " + gt_path); !st.ok()) return BadInput("correct", st);
  }
  if (Status st = ValidatePredictions(pred); !st.ok()) return BadInput("correct", st);
  OutputDir out;
  if (Status st = out.Open(out_dir, overwrite); !st.ok()) return UsageError("correct", st.message());

  if (!gt_path.empty()) {
    ro.gt = &gt;
    ro.gt_name = "--gt " + gt_path;
  }
  const bool histograms = cfg.loop.enabled && !pred.has_descriptors();
  PredictionsSource source(pred, histograms ? cfg.keyframes.regular_interval : 0, consistency);
  return RunOnline(ro, &source, &out, json);
}

const cli::Command kCmd{"correct", "apply the SURE-Map correction to exported predictions (DIR layout)",
                        RunCorrect};

}  // namespace
}  // namespace sure::app
