// suremap eval recon: dense-reconstruction metrics of a predicted point cloud against a ground-truth one.
#include "surecore/eval/eval_recon.h"

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>

#include "apps/command.h"
#include "surecore/io/ply_io.h"

namespace {

constexpr const char* kUsage =
    "usage: suremap eval recon --pred P.ply --gt G.ply [--threshold 0.05] [--voxel 0.0078125] [--no-icp] "
    "[--umeyama] [--json]\n"
    "\n"
    "Accuracy, completeness, Chamfer distance (m) and precision / recall / F1 (%) at --threshold of a "
    "predicted\n"
    "cloud against the ground truth (LingBot-Map / SURE-Map protocol): both clouds voxel down-sampled, the\n"
    "prediction registered onto the ground truth by point-to-point ICP (identity start, 0.1 m, 20 "
    "iterations;\n"
    "--no-icp skips it), then nearest-neighbour distances both ways. The clouds must already share a frame\n"
    "(--umeyama: the two files are per-pixel correspondences, same length and order, as the official\n"
    "benchmark's grids of pixels valid in both; the prediction is first mapped by their Sim(3) Umeyama "
    "fit).\n"
    "Definitions as Robbyant/lingbot-map benchmark/ (7-Scenes: voxel 4/512 m, ICP 0.1 m, tau 0.05 m).\n"
    "  --json     print one JSON object (acc, comp, chamfer, precision, recall, f1, pred_points, "
    "gt_points)\n";

int run(int argc, char** argv) {
  sure::cli::Args args(argc, argv);
  if (args.flag("help") || args.flag("h")) {
    std::fputs(kUsage, stdout);
    return 0;
  }
  const std::string pred_path = args.get("pred"), gt_path = args.get("gt");
  const std::string tau_s = args.get("threshold", "0.05"), voxel_s = args.get("voxel", "0.0078125");
  const bool json = args.flag("json"), no_icp = args.flag("no-icp"), umeyama = args.flag("umeyama");
  auto usage_error = [](const std::string& msg) {
    std::fprintf(stderr, "suremap eval recon: %s (see --help)\n", msg.c_str());
    return 2;
  };
  if (const std::string left = args.leftover(); !left.empty()) return usage_error(left);
  if (pred_path.empty() || gt_path.empty()) return usage_error("--pred and --gt are required");
  sure::core::ReconEvalConfig cfg;
  char* end = nullptr;
  cfg.threshold = std::strtod(tau_s.c_str(), &end);
  if (*end != '\0' || !(cfg.threshold > 0) || !std::isfinite(cfg.threshold))
    return usage_error("--threshold expects a positive distance in metres");
  cfg.voxel = std::strtod(voxel_s.c_str(), &end);
  if (*end != '\0' || !(cfg.voxel >= 0) || !std::isfinite(cfg.voxel))
    return usage_error("--voxel expects a non-negative size in metres (0 = no down-sampling)");
  cfg.icp = !no_icp;
  sure::core::PointCloud pred, gt;
  for (auto [path, cloud] : {std::pair{&pred_path, &pred}, std::pair{&gt_path, &gt}})
    if (auto st = sure::core::ReadPly(*path, cloud); !st.ok()) {
      std::fprintf(stderr, "suremap eval recon: %s\n", st.message().c_str());
      return 2;
    } else if (cloud->points.empty()) {
      std::fprintf(stderr, "suremap eval recon: %s: no vertices\n", path->c_str());
      return 2;
    }
  double umeyama_scale = 1.0;
  if (umeyama) {
    sure::core::UmeyamaResult u;
    if (auto st = sure::core::AlignPixelCorrespondences(pred.points, gt.points, &u); !st.ok()) {
      std::fprintf(stderr, "suremap eval recon: --umeyama: %s\n", st.message().c_str());
      return 2;
    }
    for (auto& p : pred.points) p = u.scale * (u.R * p) + u.t;
    umeyama_scale = u.scale;
  }
  sure::core::ReconMetrics m;
  if (auto st = sure::core::EvaluateReconstruction(pred.points, gt.points, cfg, &m); !st.ok()) {
    std::fprintf(stderr, "suremap eval recon: %s against %s: %s\n", pred_path.c_str(), gt_path.c_str(),
                 st.message().c_str());
    return 2;
  }
  if (json)
    std::printf(
        "{\"acc\": %.9g, \"comp\": %.9g, \"chamfer\": %.9g, \"precision\": %.9g, \"recall\": %.9g, "
        "\"f1\": %.9g, \"threshold\": %.9g, \"pred_points\": %d, \"gt_points\": %d, \"icp_iterations\": "
        "%d, \"umeyama_scale\": %.9g}\n",
        m.acc, m.comp, m.chamfer, m.precision, m.recall, m.f1, cfg.threshold, m.pred_points, m.gt_points,
        m.icp_iterations, umeyama_scale);
  else
    std::printf(
        "reconstruction vs GT (tau %.4g m; %d / %d points after down-sampling)\n  acc        %.6f m\n"
        "  comp       %.6f m\n  chamfer    %.6f m\n  precision  %.3f %%\n  recall     %.3f %%\n"
        "  f1         %.3f %%\n",
        cfg.threshold, m.pred_points, m.gt_points, m.acc, m.comp, m.chamfer, m.precision, m.recall, m.f1);
  return 0;
}

const sure::cli::Command kCmd{"eval recon", "Acc / Comp / Chamfer / F1 of a predicted PLY against a GT PLY",
                              run};

}  // namespace
