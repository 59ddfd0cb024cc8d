// suremap run: the online SURE-Map loop with the LingBot-Map runtime. The front end parses the options,
// opens the model and the images and hands a BackboneSource (source_backbone.h: streaming session, σ head or
// proxy, window inference on the worker thread) to the OnlineRunner (online/runner.h), which does the rest.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "apps/command.h"
#include "apps/suremap/common/cli_util.h"
#include "apps/suremap/online/runner.h"
#include "apps/suremap/sources/kv_keyframes.h"
#include "apps/suremap/sources/source_backbone.h"
#include "kernels/parallel.h"
#include "surecore/io/image_io.h"

namespace sure::app {
namespace {

constexpr const char* kHelp =
    "usage: suremap run --model M.surew --images DIR|LIST|FILE.y4m|- --out OUT [options]\n"
    "  The online SURE-Map loop: LingBot-Map streaming, uncertainty-weighted GN per edge, keyframe-window\n"
    "  full-attention inference on a worker thread feeding the scale recalibration, dense-point filtering.\n"
    "  Images: a folder of .jpg/.jpeg/.png frames (sorted by name) or a text file listing one path per line\n"
    "  (relative to the list's folder), a YUV4MPEG2 file (FILE.y4m) or a y4m stream on stdin (-, e.g. from\n"
    "  ffmpeg -f yuv4mpegpipe; 8-bit 4:2:0, 4:2:2, 4:4:4, mono); the official crop-mode preprocessing.\n"
    "  --realtime              y4m: drop the oldest waiting frame when the model falls behind (counted in\n"
    "                          report.json source.dropped_frames) instead of making the input wait\n"
    "  --width W               model input width (default 518)\n"
    "  --scale-frames n        scale frames (the KV cache's first frames, kept; run jointly in phase 1;\n"
    "                          default 8)\n"
    "  --kv-window k           KV window: cached frames kept besides the scale frames (default 64; old\n"
    "                          spelling --window still accepted)\n"
    "  --kv-keyframe-interval auto|N  which streamed frames enter the KV cache (old spelling\n"
    "                          --keyframe-interval still accepted): N = every N-th; auto (default) = every\n"
    "                          ceil(L/320)-th of an input of known length L > 320 (else every frame), and "
    "for\n"
    "                          a live stream an adaptive rule (flow to the last kept frame, at most 30 "
    "apart)\n"
    "  --kv-max-frames M       kept frames per session (default n + 320: LingBot-Map was trained on 320\n"
    "                          views; at most 1024, the 3D-RoPE table); past it the stream continues in a\n"
    "                          new session re-anchored on the last n kept frames and aligned by Sim(3) over\n"
    "                          them (LingBot-Map's windowed mode; report.json source.restarts)\n"
    "  --precision fp32|bf16|q8  weights and KV cache, as for infer (default fp32)\n"
    "  --kv-dtype f32|bf16|q8  the KV cache's storage instead of the precision's (accuracy studies)\n"
    "  --threads T             worker threads (default: all)\n"
    "  --uncertainty auto|head|consistency|none   sigma source (auto: the head if the model has one, else\n"
    "                          consistency = depth-reprojection residuals between consecutive frames)\n"
    "  --no-windows            no keyframe-window inference (no scale recalibration)\n"
    "  --kf-interval I         a fixed (corrector) keyframe every I frames (default 5, the authors' value)\n"
    "  --kf-window-size K      keyframes per keyframe-window inference (default 20)\n"
    "  --kf-window-every E     a window every E fixed keyframes once K exist (default 10)\n"
    "  --loop-closure          online loop closure: retrieval over the backbone's per-frame DINO descriptor "
    "at\n"
    "                          fixed keyframes; a candidate (i, j) is verified by window inference over a "
    "few\n"
    "                          frames around both ends (re-read from disk; on the window worker), the "
    "window's\n"
    "                          relative pose brought to the stream's scale by the depth ratio eta; accepted\n"
    "                          loops -> Sim(3) pose-graph optimisation of the corrected trajectory\n"
    "  --loop-verify window|icp  verification by the backbone window (default) or by ICP on the stored "
    "depths\n"
    "  --loop-min-similarity S  retrieval threshold (cosine, default 0.85)\n"
    "  --loop-min-gap N        a loop joins frames more than N frames apart (default 0: one window\n"
    "                          stride, --kf-window-every x --kf-interval frames)\n"
    "  --loop-memory MiB       budget of the keyframes kept for loop retrieval (stored depth + descriptor;\n"
    "                          default 256); past it the keyframe nearest its predecessor is forgotten\n"
    "  --allow-resize          resize frames whose size differs from the first one instead of failing\n"
    "  --gt FILE               TUM ground truth with stamps = frame positions: ATE per stage in report.json\n"
    "  --overwrite             write into a non-empty OUT\n"
    "  --save-depth            also write OUT/depth/%06d.png (16-bit, value/1000 = model units)\n"
    "  --save-uncertainty      also write OUT/uncertainty/%06d.png (colour-mapped sigma)\n"
    "  --no-map                skip points.ply\n"
    "  --json                  print report.json's summary on stdout\n"
    "  --quiet                 no progress on stderr\n"
    "  --max-pixels N          refuse images above N pixels, from their header (default 50000000)\n";

struct RunArgs {
  std::string model_path, images, out_dir, gt_path, unc, loop_verify;
  bool overwrite = false, json = false;
  int width = 518;
  bool allow_resize = false, realtime = false;
  SessionOptions so;
  RunnerOptions ro;
};

// The options; 0 when they are good, else the exit code of the usage error already printed.
int ParseRunArgs(cli::Args& args, RunArgs* a) {
  a->model_path = args.get("model");
  a->images = args.get("images");
  a->out_dir = args.get("out");
  a->gt_path = args.get("gt");
  a->unc = args.get("uncertainty", "auto");
  a->loop_verify = args.get("loop-verify", "window");
  const std::string prec_s = args.get("precision", "fp32");
  a->overwrite = args.flag("overwrite");
  a->json = args.flag("json");
  a->allow_resize = args.flag("allow-resize");
  a->realtime = args.flag("realtime");
  RunnerOptions& ro = a->ro;
  ReadOutputFlags(args, &ro);
  core::Config& cfg = ro.pipeline.cfg;
  cfg.corrector.recalibrate_scale = !args.flag("no-windows");
  cfg.loop.enabled = args.flag("loop-closure");
  ro.pipeline.spill_chain = true;  // a stream without an end: the settled poses wait on disk
  SessionOptions& so = a->so;
  if (!ParseInt(args.get("width", "518"), 14, 8192, &a->width))
    return UsageError("run", "--width must be an integer >= 14");
  if (!ParseInt(args.get("scale-frames", "8"), 1, 1024, &so.scale_frames))
    return UsageError("run", "--scale-frames must be >= 1");
  if (!ParseInt(GetRenamed(args, "kv-window", "window", "64"), 1, 1 << 20, &so.window))
    return UsageError("run", "--kv-window must be >= 1");
  const std::string kf_s = GetRenamed(args, "kv-keyframe-interval", "keyframe-interval", "auto");
  so.keyframe_interval = 0;  // auto (kv_keyframes.h)
  if (kf_s != "auto" && !ParseInt(kf_s, 1, 1 << 20, &so.keyframe_interval))
    return UsageError("run", "--kv-keyframe-interval must be auto or an integer >= 1");
  const int max_frames = std::min(1024, so.scale_frames + KvKeyframer::kKeptTarget);
  if (!ParseInt(args.get("kv-max-frames", std::to_string(max_frames)), 2, 1024, &so.max_frames) ||
      so.max_frames <= so.scale_frames)
    return UsageError("run", "--kv-max-frames must be an integer in [scale frames + 1, 1024]");
  if (!ParseInt(args.get("threads", std::to_string(kernels::max_threads())), 1, 1024, &so.threads))
    return UsageError("run", "--threads must be an integer in [1, 1024]");
  if (!parse_precision(prec_s, &so.precision))
    return UsageError("run", "--precision must be fp32, bf16 or q8");
  if (const std::string kv = args.get("kv-dtype"); !kv.empty() && !parse_kv_type(kv, &so.kv_type.emplace()))
    return UsageError("run", "--kv-dtype must be f32, bf16 or q8");
  if (!ParseInt(args.get("kf-interval", "5"), 1, 100000, &cfg.keyframes.regular_interval))
    return UsageError("run", "--kf-interval must be an integer >= 1");
  if (!ParseInt(args.get("kf-window-size", "20"), 2, 1000, &cfg.keyframes.window_size))
    return UsageError("run", "--kf-window-size must be an integer >= 2");
  if (!ParseInt(args.get("kf-window-every", "10"), 1, 100000, &cfg.keyframes.window_every))
    return UsageError("run", "--kf-window-every must be an integer >= 1");
  if (const std::string bad = ReadLoopRetrievalFlags(args, &cfg.loop.retrieval); !bad.empty())
    return UsageError("run", bad);
  if (!ReadMaxPixels(args)) return UsageError("run", "--max-pixels must be a positive integer");
  int loop_mib = 256;
  if (!ParseInt(args.get("loop-memory", "256"), 1, 1 << 20, &loop_mib))
    return UsageError("run", "--loop-memory must be an integer number of MiB >= 1");
  cfg.loop.memory_bytes = static_cast<long long>(loop_mib) << 20;
  if (a->loop_verify != "window" && a->loop_verify != "icp")
    return UsageError("run", "--loop-verify must be window or icp");
  if (const std::string left = args.leftover(); !left.empty()) return UsageError("run", left);
  if (a->model_path.empty() || a->images.empty() || a->out_dir.empty())
    return UsageError("run", "--model, --images and --out are required (see --help)");
  if (a->unc != "auto" && a->unc != "head" && a->unc != "consistency" && a->unc != "none")
    return UsageError("run", "--uncertainty must be auto, head, consistency or none");
  cfg.filter.max_depth = 80.0;
  cfg.loop.verify_by_icp = a->loop_verify == "icp";
  ro.loop_closure = !cfg.loop.enabled ? "off"
                                      : std::string("backbone DINO descriptors, ") +
                                            (cfg.loop.verify_by_icp ? "ICP on the stored keyframe depths"
                                                                    : "window inference");
  return 0;
}

// The stamps --gt is associated with: the images' names when every one is a number (a TUM rgb/ folder:
// 1305031102.175304.png), else the frame positions 0, 1, 2, ...
std::vector<double> FrameStamps(const std::vector<std::string>& files) {
  std::vector<double> stamps;
  for (const std::string& f : files) {
    const std::string stem = std::filesystem::path(f).stem().string();
    char* end = nullptr;
    const double v = std::strtod(stem.c_str(), &end);
    if (stem.empty() || *end != '\0' || !std::isfinite(v)) break;
    stamps.push_back(v);
  }
  if (stamps.size() == files.size()) return stamps;
  stamps.clear();
  for (size_t k = 0; k < files.size(); ++k) stamps.push_back(static_cast<double>(k));
  return stamps;
}

int RunRun(int argc, char** argv) {
  cli::Args args(argc, argv);
  if (args.flag("help")) {
    std::fputs(kHelp, stdout);
    return 0;
  }
  RunArgs a;
  if (const int rc = ParseRunArgs(args, &a); rc != 0) return rc;

  // Inputs first: nothing is written before the model, the frame list (every file's header) and the ground
  // truth are known good (a file whose pixels fail to decode later makes the run remove what it wrote:
  // outputs.h; a y4m stream that breaks ends like its end, its good frames' outputs kept).
  std::unique_ptr<FrameReader> reader;
  if (Status st = OpenFrameReader(a.images, a.realtime, &reader); !st.ok()) return BadInput("run", st);
  std::vector<std::string> files;
  if (const std::vector<std::string>* list = reader->files()) files = *list;
  core::ImageInfo first;
  for (const std::string& f : files) {
    core::ImageInfo info;
    if (Status st = core::ReadImageInfo(f, &info); !st.ok()) return BadInput("run", st);
    if (&f == &files[0]) first = info;
    if (!a.allow_resize && (info.w != first.w || info.h != first.h))
      return UsageError("run", strformat("%s is %dx%d, the first frame %dx%d (frames keep one size unless "
                                         "--allow-resize)",
                                         f.c_str(), info.w, info.h, first.w, first.h));
  }
  core::Trajectory gt;
  if (!a.gt_path.empty()) {
    if (Status st = core::ReadTumTrajectory(a.gt_path, &gt); !st.ok()) return BadInput("run", st);
    if (!reader->files() && reader->frames() < 0)
      return UsageError("run", "--gt needs an input of known length (a folder, a list or a y4m file)");
    a.ro.gt_stamps =
        reader->files() ? FrameStamps(files) : FrameStamps(std::vector<std::string>(reader->frames()));
    if (Status st = CheckGroundTruth(gt, a.ro.gt_stamps, "--gt " + a.gt_path); !st.ok())
      return BadInput("run", st);
  }
  std::unique_ptr<Model> model;
  if (Status st = Model::open(a.model_path, a.so.precision, &model); !st.ok()) return BadInput("run", st);
  if (const std::string warn = model->weights().warning(); !warn.empty())
    std::fprintf(stderr, "suremap run: warning: %s\n", warn.c_str());
  if (a.unc == "head" && !model->sigma_head())
    return UsageError("run", a.model_path + " has no uncertainty head (try --uncertainty consistency)");
  const SigmaSource sigma = a.unc == "head" || (a.unc == "auto" && model->sigma_head()) ? SigmaSource::head
                            : a.unc == "consistency" || a.unc == "auto" ? SigmaSource::consistency
                                                                        : SigmaSource::none;
  PreprocessOptions pre;
  pre.width = a.width;
  pre.patch_size = model->arch().patch_size;
  pre.allow_resize = a.allow_resize;
  std::unique_ptr<BackboneSource> source;
  if (Status st = BackboneSource::Open(*model, a.model_path, std::move(reader), pre, a.so, sigma, &source);
      !st.ok())
    return BadInput("run", st);
  OutputDir out;
  if (Status st = out.Open(a.out_dir, a.overwrite); !st.ok()) return UsageError("run", st.message());

  a.ro.command = "run";
  a.ro.checkpoint_every = 50;
  if (!a.gt_path.empty()) {
    a.ro.gt = &gt;
    a.ro.gt_name = "--gt " + a.gt_path;
  }
  return RunOnline(a.ro, source.get(), &out, a.json);
}

const cli::Command kCmd{"run", "the online SURE-Map loop on a folder of images with a .surew model", RunRun};

}  // namespace
}  // namespace sure::app
