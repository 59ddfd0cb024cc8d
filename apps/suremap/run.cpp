// suremap run: the online SURE-Map loop with the LingBot-Map runtime. Frame by frame: backbone streaming
// (runtime/session.h), σ from the model's uncertainty head (or the consistency proxy, or none), then the
// Pipeline (GN per edge, keyframes); a due keyframe window runs on one worker thread with full attention
// (runtime/window.h, sharing the immutable Model) while streaming continues, and its result feeds the scale
// recalibration when it completes (checked after every frame, waited for at the end). With --loop-closure the
// backbone's per-frame descriptor feeds retrieval; each loop candidate is verified by a short window over
// frames around both ends (re-read from disk) on the same worker queue, or by ICP in the Corrector.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <deque>
#include <filesystem>
#include <future>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "apps/command.h"
#include "apps/suremap/cli_util.h"
#include "apps/suremap/consistency_uncertainty.h"
#include "apps/suremap/outputs.h"
#include "apps/suremap/pipeline.h"
#include "apps/suremap/progress.h"
#include "apps/suremap/report_html.h"
#include "kernels/parallel.h"
#include "runtime/model.h"
#include "runtime/preprocess.h"
#include "runtime/session.h"
#include "runtime/window.h"
#include "surecore/io/atomic_file.h"
#include "surecore/loop_closure.h"

namespace sure::app {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

constexpr const char* kHelp =
    "usage: suremap run --model M.surew --images DIR|LIST --out OUT [options]\n"
    "  The online SURE-Map loop: LingBot-Map streaming, uncertainty-weighted GN per edge, keyframe-window\n"
    "  full-attention inference on a worker thread feeding the scale recalibration, dense-point filtering.\n"
    "  Images: a folder of .jpg/.jpeg/.png frames (sorted by name) or a text file listing one path per line\n"
    "  (relative to the list's folder); the official crop-mode preprocessing.\n"
    "  --width W               model input width (default 518)\n"
    "  --scale-frames n        anchor frames run jointly in phase 1 (default 8)\n"
    "  --window k              cached frames kept besides the anchors (default 64)\n"
    "  --keyframe-interval N   every N-th streamed frame enters the KV cache (default 1)\n"
    "  --precision fp32|bf16   aggregator precision (default fp32)\n"
    "  --threads T             worker threads (default: all)\n"
    "  --uncertainty auto|head|consistency|none   sigma source (auto: the head if the model has one, else\n"
    "                          consistency = depth-reprojection residuals between consecutive frames)\n"
    "  --no-windows            no keyframe-window inference (no scale recalibration)\n"
    "  --kf-interval I         a fixed keyframe every I frames (default 5, the authors' value)\n"
    "  --kf-window-size K      keyframes per window inference (default 20)\n"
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
    "  --loop-min-gap N        a loop joins frames more than N frames apart (default 30)\n"
    "  --allow-resize          resize frames whose size differs from the first one instead of failing\n"
    "  --gt FILE               TUM ground truth with stamps = frame positions: ATE per stage in report.json\n"
    "  --overwrite             write into a non-empty OUT\n"
    "  --save-depth            also write OUT/depth/%06d.png (16-bit, value/1000 = model units)\n"
    "  --save-uncertainty      also write OUT/uncertainty/%06d.png (colour-mapped sigma)\n"
    "  --no-map                skip points.ply\n"
    "  --json                  print report.json's summary on stdout\n"
    "  --quiet                 no progress on stderr\n";

Status ListImages(const std::string& src, std::vector<std::string>* files) {
  std::error_code ec;
  files->clear();
  if (fs::is_directory(src, ec)) {
    for (const auto& e : fs::directory_iterator(src, ec)) {
      if (!e.is_regular_file()) continue;
      std::string ext = e.path().extension().string();
      std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return std::tolower(c); });
      if (ext == ".jpg" || ext == ".jpeg" || ext == ".png") files->push_back(e.path().string());
    }
    if (ec) return Status::Error("cannot list " + src + ": " + ec.message());
    std::sort(files->begin(), files->end());
    if (files->empty()) return Status::Error("no .jpg/.jpeg/.png images in " + src);
    return Status::Ok();
  }
  if (!fs::is_regular_file(src, ec))
    return Status::Error("--images " + src + " is neither a folder nor a list file");
  std::string text;
  SURE_RETURN_IF_ERROR(FromCore(core::ReadFileToString(src, &text)));
  const fs::path base = fs::path(src).parent_path();
  size_t pos = 0;
  for (int lineno = 1; pos < text.size(); ++lineno) {
    size_t end = text.find('\n', pos);
    if (end == std::string::npos) end = text.size();
    std::string line = text.substr(pos, end - pos);
    pos = end + 1;
    while (!line.empty() && (line.back() == '\r' || line.back() == ' ')) line.pop_back();
    if (line.empty() || line[0] == '#') continue;
    fs::path p(line);
    if (p.is_relative()) p = base / p;
    if (!fs::is_regular_file(p, ec))
      return Status::Error(strformat("%s:%d: no such image %s", src.c_str(), lineno, p.string().c_str()));
    files->push_back(p.string());
  }
  if (files->empty()) return Status::Error("list " + src + " names no images");
  return Status::Ok();
}

Eigen::Isometry3d ToIsometry(const std::array<float, 12>& c2w) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) T.linear()(r, c) = c2w[4 * r + c];
    T.translation()[r] = c2w[4 * r + 3];
  }
  return T;
}

core::Pinhole ToPinhole(const std::array<float, 9>& K) {
  return {K[0], K[4], K[2], K[5]};
}

enum class Sigma { head, consistency, none };

struct WindowJob {
  std::vector<int> frames;  // stream positions
  std::future<std::pair<Status, WindowPrediction>> result;
  int loop_i = -1, loop_j = -1;  // a loop-verification window for the loop (i, j); −1: a scale window
};

constexpr long kMaxLoopJobs = 8;  // loop-verification windows waiting at most

// Frames of a loop-verification window: around the older end i (i − 2, i, i + 2) and before the newer end j
// (j − 4, j − 2, j; j is the latest frame streamed), ascending, unique, inside [0, j].
std::vector<int> LoopWindowFrames(int i, int j) {
  std::vector<int> ids;
  for (int id : {i - 2, i, i + 2, j - 4, j - 2, j})
    if (id >= 0 && id <= j) ids.push_back(id);
  std::sort(ids.begin(), ids.end());
  ids.erase(std::unique(ids.begin(), ids.end()), ids.end());
  return ids;
}

// The stored (down-sampled) map of every step-th pixel of a full-resolution one.
std::vector<float> Subsample(const std::vector<float>& full, int w, int step, int sw, int sh) {
  std::vector<float> out(static_cast<size_t>(sw) * sh, 0.0f);
  const int h = static_cast<int>(full.size()) / std::max(1, w);
  for (int y = 0; y < sh && y * step < h; ++y)
    for (int x = 0; x < sw && x * step < w; ++x)
      out[static_cast<size_t>(y) * sw + x] = full[static_cast<size_t>(y * step) * w + x * step];
  return out;
}

int RunRun(int argc, char** argv) {
  cli::Args args(argc, argv);
  if (args.flag("help")) {
    std::fputs(kHelp, stdout);
    return 0;
  }
  const std::string model_path = args.get("model"), images = args.get("images"), out_dir = args.get("out"),
                    gt_path = args.get("gt"), unc = args.get("uncertainty", "auto"),
                    prec_s = args.get("precision", "fp32"), loop_verify = args.get("loop-verify", "window");
  const bool overwrite = args.flag("overwrite"), json = args.flag("json"), quiet = args.flag("quiet"),
             save_depth = args.flag("save-depth"), save_unc = args.flag("save-uncertainty"),
             no_map = args.flag("no-map"), no_windows = args.flag("no-windows"),
             allow_resize = args.flag("allow-resize"), loop_closure = args.flag("loop-closure");
  SessionOptions so;
  int width = 0;
  if (!ParseInt(args.get("width", "518"), 14, 8192, &width))
    return UsageError("run", "--width must be an integer >= 14");
  if (!ParseInt(args.get("scale-frames", "8"), 1, 1024, &so.scale_frames))
    return UsageError("run", "--scale-frames must be >= 1");
  if (!ParseInt(args.get("window", "64"), 1, 1 << 20, &so.window))
    return UsageError("run", "--window must be >= 1");
  if (!ParseInt(args.get("keyframe-interval", "1"), 1, 1 << 20, &so.keyframe_interval))
    return UsageError("run", "--keyframe-interval must be >= 1");
  if (!ParseInt(args.get("threads", std::to_string(kernels::max_threads())), 1, 1024, &so.threads))
    return UsageError("run", "--threads must be >= 1");
  if (!parse_precision(prec_s, &so.precision)) return UsageError("run", "--precision must be fp32 or bf16");
  PipelineOptions po;
  if (!ParseInt(args.get("kf-interval", "5"), 1, 100000, &po.cfg.keyframes.regular_interval))
    return UsageError("run", "--kf-interval must be an integer >= 1");
  if (!ParseInt(args.get("kf-window-size", "20"), 2, 1000, &po.cfg.keyframes.window_size))
    return UsageError("run", "--kf-window-size must be an integer >= 2");
  if (!ParseInt(args.get("kf-window-every", "10"), 1, 100000, &po.cfg.keyframes.window_every))
    return UsageError("run", "--kf-window-every must be an integer >= 1");
  if (!ParseDouble(args.get("loop-min-similarity", "0.85"), -1.0, 1.0, &po.cfg.loop.retrieval.min_similarity))
    return UsageError("run", "--loop-min-similarity must be a number in [-1, 1]");
  if (!ParseInt(args.get("loop-min-gap", "30"), 1, 1 << 20, &po.cfg.loop.retrieval.min_gap))
    return UsageError("run", "--loop-min-gap must be an integer >= 1");
  if (loop_verify != "window" && loop_verify != "icp")
    return UsageError("run", "--loop-verify must be window or icp");
  if (const std::string left = args.leftover(); !left.empty()) return UsageError("run", left);
  if (model_path.empty() || images.empty() || out_dir.empty())
    return UsageError("run", "--model, --images and --out are required (see --help)");
  if (unc != "auto" && unc != "head" && unc != "consistency" && unc != "none")
    return UsageError("run", "--uncertainty must be auto, head, consistency or none");

  // Inputs first: nothing is written before the model and the frame list are known good.
  std::vector<std::string> files;
  if (Status st = ListImages(images, &files); !st.ok()) return BadInput("run", st);
  core::Trajectory gt;
  if (!gt_path.empty())
    if (Status st = FromCore(core::ReadTumTrajectory(gt_path, &gt)); !st.ok()) return BadInput("run", st);
  std::unique_ptr<Model> model;
  if (Status st = Model::open(model_path, so.precision, &model); !st.ok()) return BadInput("run", st);
  Sigma sigma = Sigma::none;
  if (unc == "head" && !model->sigma_head())
    return UsageError("run", model_path + " has no uncertainty head (try --uncertainty consistency)");
  if (unc == "head" || (unc == "auto" && model->sigma_head()))
    sigma = Sigma::head;
  else if (unc == "consistency" || unc == "auto")
    sigma = Sigma::consistency;
  const char* sigma_name = sigma == Sigma::head          ? "head (FlowSigmaHead)"
                           : sigma == Sigma::consistency ? "consistency (depth-reprojection residuals)"
                                                         : "none (unit weights)";
  PreprocessOptions pre_opt;
  pre_opt.width = width;
  pre_opt.patch_size = model->config().patch;
  pre_opt.allow_resize = allow_resize;
  StreamPreprocessor pre(pre_opt);
  ImageU8 first;
  if (Status st = pre.load_and_process(files[0], &first); !st.ok()) return BadInput("run", st);
  std::unique_ptr<StreamingSession> session;
  if (Status st = StreamingSession::create(*model, first.height, first.width, so, &session); !st.ok())
    return BadInput("run", st);
  OutputDir out;
  if (Status st = out.Open(out_dir, overwrite); !st.ok()) return UsageError("run", st.message());

  po.build_map = !no_map;
  po.cfg.filter.max_depth = 80.0;
  po.cfg.corrector.recalibrate_scale = !no_windows;
  po.cfg.loop.enabled = loop_closure;
  po.cfg.loop.verify_by_icp = loop_verify == "icp";
  const std::string loop_source =
      !loop_closure ? "off"
                    : std::string("backbone DINO descriptors, ") +
                          (loop_verify == "icp" ? "ICP on the stored keyframe depths" : "window inference");
  Pipeline pipe(po);
  WindowOptions wo;
  wo.threads = so.threads;
  wo.precision = so.precision;

  const int n = static_cast<int>(files.size());
  std::map<int, ImageU8> held;  // preprocessed frames whose outputs are still pending, and keyframes
  std::deque<WindowJob> jobs;   // front = running (one worker), others queued
  std::vector<int> keyframes;   // fixed and midpoint keyframes, ascending
  std::vector<double> stamps, backbone_ms(n, 0.0), correct_ms(n, 0.0);
  std::vector<float> prev_depth;
  core::Pinhole prev_K;
  Eigen::Isometry3d prev_pose = Eigen::Isometry3d::Identity();
  int windows_run = 0;
  Progress progress("run", n, quiet);

  auto start_job = [&](WindowJob& job) {
    std::vector<ImageU8> frames;
    std::vector<int> ids;
    if (job.loop_i >= 0) {  // loop windows re-read their (old) frames from disk: no image is kept for them
      for (int id : job.frames) {
        ImageU8 im;
        if (pre.load_and_process(files[id], &im).ok()) frames.push_back(std::move(im)), ids.push_back(id);
      }
    } else {
      for (int id : job.frames)  // a keyframe whose image is gone (never expected) is left out of the window
        if (auto it = held.find(id); it != held.end()) frames.push_back(it->second), ids.push_back(id);
    }
    job.result = std::async(std::launch::async, [&model, wo, frames = std::move(frames), ids]() {
      if (ids.size() < 2) return std::pair<Status, WindowPrediction>{Status::Ok(), {}};
      std::pair<Status, WindowPrediction> r;
      std::vector<const ImageU8*> ptrs;
      for (const ImageU8& im : frames) ptrs.push_back(&im);
      std::vector<FrameOutput> wout;
      r.first = run_window(*model, ptrs, wo, &wout);
      if (!r.first.ok()) return r;
      WindowPrediction& w = r.second;
      w.name = "window_" + std::to_string(ids.back());
      w.frames = ids;
      w.w = frames[0].width;
      w.h = frames[0].height;
      for (const FrameOutput& f : wout) {
        w.world_T_cam.push_back(ToIsometry(f.c2w));
        w.depth.push_back(f.depth);
      }
      return r;
    });
  };
  // A finished loop window becomes a LoopMeasurement (or a rejected loop with the reason).
  auto apply_loop = [&](const WindowJob& job, const std::pair<Status, WindowPrediction>& r) {
    const int i = job.loop_i, j = job.loop_j;
    if (!r.first.ok()) return (void)pipe.RejectLoop(i, j, "window inference: " + r.first.message());
    const WindowPrediction& w = r.second;
    const auto at = [&](int id) {
      const auto it = std::find(w.frames.begin(), w.frames.end(), id);
      return it == w.frames.end() ? -1 : static_cast<int>(it - w.frames.begin());
    };
    const int ki = at(i), kj = at(j);
    if (ki < 0 || kj < 0) return (void)pipe.RejectLoop(i, j, "loop window lacks an end frame");
    std::vector<float> si, sj;
    int wi = 0, hi = 0, wj = 0, hj = 0;
    core::WindowLoopInput in;
    if (!pipe.corrector().LoopDepth(i, &si, &wi, &hi, &in.K_i) ||
        !pipe.corrector().LoopDepth(j, &sj, &wj, &hj, &in.K_j) || wi != wj || hi != hj)
      return (void)pipe.RejectLoop(i, j, "no stored stream depth at a loop end");
    int step = 1;  // the corrector's down-sampling: stored width = ceil(w / step)
    while (step < 64 && (w.w + step - 1) / step > wi) ++step;
    const std::vector<float> di = Subsample(w.depth[ki], w.w, step, wi, hi),
                             dj = Subsample(w.depth[kj], w.w, step, wj, hj);
    in.i = i;
    in.j = j;
    in.window_T_i = w.world_T_cam[ki];
    in.window_T_j = w.world_T_cam[kj];
    in.window_i = {di.data(), wi, hi, wi};
    in.window_j = {dj.data(), wj, hj, wj};
    in.stream_i = {si.data(), wi, hi, wi};
    in.stream_j = {sj.data(), wj, hj, wj};
    const core::WindowLoopResult m = core::MeasurementFromWindow(in, po.cfg.scale);
    if (!m.ok) return (void)pipe.RejectLoop(i, j, m.reason);
    (void)pipe.AddLoopMeasurement(m.measurement);
  };
  // Applies finished windows (blocking: wait for all); starts the next queued one.
  auto drain = [&](bool block, int frame) -> Status {
    while (!jobs.empty()) {
      WindowJob& j = jobs.front();
      if (!j.result.valid()) start_job(j);
      if (!block && j.result.wait_for(std::chrono::seconds(0)) != std::future_status::ready) break;
      auto r = j.result.get();
      if (j.loop_i >= 0) {
        apply_loop(j, r);
        jobs.pop_front();
        continue;
      }
      if (!r.first.ok()) return Status::Error("window inference: " + r.first.message());
      if (r.second.frames.size() >= 2) {
        pipe.AddWindow(r.second, frame);
        ++windows_run;
      }
      jobs.pop_front();
    }
    if (!jobs.empty() && !jobs.front().result.valid()) start_job(jobs.front());
    return Status::Ok();
  };

  ReportThumbnails thumbs;
  auto consume = [&](FrameOutput& fo) -> Status {
    const auto c0 = Clock::now();
    StreamFrame f;
    f.world_T_cam = ToIsometry(fo.c2w);
    f.K = ToPinhole(fo.K);
    f.w = session->width();
    f.h = session->height();
    f.depth = std::move(fo.depth);
    const size_t hw = f.depth.size();
    if (sigma == Sigma::head && fo.sigma_logvar.size() == 2 * hw) {
      f.log_var_u.assign(fo.sigma_logvar.begin(), fo.sigma_logvar.begin() + hw);
      f.log_var_v.assign(fo.sigma_logvar.begin() + hw, fo.sigma_logvar.end());
    } else if (sigma == Sigma::consistency) {
      ConsistencyLogVariance(f.depth, f.K, prev_depth, prev_K, f.w, f.h, prev_pose.inverse() * f.world_T_cam,
                             &f.log_var_u);
      f.log_var_v = f.log_var_u;
    }
    const ImageU8& img = held.at(fo.index);
    f.rgb = img.rgb;
    if (loop_closure) f.descriptor = fo.descriptor;
    const core::FrameReport& rep = pipe.Push(f);
    thumbs.Offer(pipe.frames() - 1, f);
    if (rep.keyframe.window_due) {
      WindowJob sj;
      sj.frames = rep.keyframe.window;
      jobs.push_back(std::move(sj));
    }
    // --loop-verify window: one loop window per keyframe (the best candidate) and at most kMaxLoopJobs
    // waiting, so loop verification cannot starve the scale windows; the others are answered as skipped.
    for (const core::LoopCandidate& c : rep.loop_requests) {
      const long waiting =
          std::count_if(jobs.begin(), jobs.end(), [](const WindowJob& jb) { return jb.loop_i >= 0; });
      if (&c != &rep.loop_requests.front() || waiting >= kMaxLoopJobs) {
        pipe.RejectLoop(c.match, c.query,
                        waiting >= kMaxLoopJobs
                            ? "not verified: loop-window queue full"
                            : "not verified: one loop window per keyframe (best candidate)");
        continue;
      }
      WindowJob lj;
      lj.frames = LoopWindowFrames(c.match, c.query);
      lj.loop_i = c.match;
      lj.loop_j = c.query;
      jobs.push_back(std::move(lj));
    }
    // Keep the keyframes' images (fixed and midpoints) for the windows. Once a fixed keyframe arrives, no
    // earlier frame can become a midpoint: drop the other images before it, and keyframes no window will
    // reach.
    if (rep.keyframe.fixed) keyframes.push_back(fo.index);
    if (rep.keyframe.midpoint >= 0)
      keyframes.insert(std::lower_bound(keyframes.begin(), keyframes.end(), rep.keyframe.midpoint),
                       rep.keyframe.midpoint);
    SURE_RETURN_IF_ERROR(drain(false, fo.index));
    if (rep.keyframe.fixed) {
      const size_t keep = 2 * static_cast<size_t>(po.cfg.keyframes.window_size);
      const int oldest_kf = keyframes.size() > keep ? keyframes[keyframes.size() - keep] : 0;
      for (auto it = held.begin(); it != held.end() && it->first < fo.index;) {
        const bool kf =
            std::binary_search(keyframes.begin(), keyframes.end(), it->first) && it->first >= oldest_kf;
        bool queued = false;
        for (const WindowJob& jb : jobs)
          queued |=
              jb.loop_i < 0 && std::find(jb.frames.begin(), jb.frames.end(), it->first) != jb.frames.end();
        it = kf || queued ? std::next(it) : held.erase(it);
      }
    }
    correct_ms[fo.index] = std::chrono::duration<double, std::milli>(Clock::now() - c0).count();
    if (save_depth) SURE_RETURN_IF_ERROR(WriteDepthPng(out, fo.index, f.w, f.h, f.depth));
    if (save_unc && !f.log_var_u.empty())
      SURE_RETURN_IF_ERROR(WriteUncertaintyPng(out, fo.index, f.w, f.h, f.log_var_u, f.log_var_v));
    prev_depth = std::move(f.depth);
    prev_K = f.K;
    prev_pose = f.world_T_cam;
    stamps.push_back(fo.index);
    if (fo.index % 50 == 49) SURE_RETURN_IF_ERROR(WriteTrajectories(out, pipe, stamps));
    return Status::Ok();
  };

  const auto t0 = Clock::now();
  std::vector<FrameOutput> outs;
  for (int i = 0; i < n; ++i) {
    ImageU8 img;
    if (i == 0)
      img = std::move(first);
    else if (Status st = pre.load_and_process(files[i], &img); !st.ok())
      return BadInput("run", st);
    held[i] = img;
    const auto b0 = Clock::now();
    outs.clear();
    if (Status st = session->push(img, &outs); !st.ok()) return Fail("run", st);
    const double b_ms = std::chrono::duration<double, std::milli>(Clock::now() - b0).count();
    // Phase 1 emits n frames at once: its time is shared by them.
    for (const FrameOutput& fo : outs) backbone_ms[fo.index] = b_ms / std::max<size_t>(1, outs.size());
    for (FrameOutput& fo : outs)
      if (Status st = consume(fo); !st.ok()) return Fail("run", st);
    progress.Update(i + 1);
  }
  outs.clear();
  if (Status st = session->finish(&outs); !st.ok()) return Fail("run", st);
  for (FrameOutput& fo : outs)
    if (Status st = consume(fo); !st.ok()) return Fail("run", st);
  if (Status st = drain(true, n - 1); !st.ok()) return Fail("run", st);
  progress.Finish();
  const double secs = std::chrono::duration<double>(Clock::now() - t0).count();
  if (Status st = WriteTrajectories(out, pipe, stamps); !st.ok()) return Fail("run", st);
  if (!no_map)
    if (Status st = WritePointCloud(out, pipe); !st.ok()) return Fail("run", st);

  double b_sum = 0, c_sum = 0;
  std::vector<std::string> timing;
  for (int i = 0; i < n; ++i) {
    b_sum += backbone_ms[i];
    c_sum += correct_ms[i];
    timing.push_back(Json()
                         .integer("frame", i)
                         .num("backbone_ms", backbone_ms[i])
                         .num("correction_ms", correct_ms[i])
                         .done());
  }
  Json j;
  j.str("command", "run").str("version", SURE_VERSION).str("model", model_path).integer("frames", n);
  j.integer("width", session->width()).integer("height", session->height());
  j.raw("options", Json()
                       .integer("scale_frames", so.scale_frames)
                       .integer("window", so.window)
                       .integer("keyframe_interval", so.keyframe_interval)
                       .str("precision", precision_name(so.precision))
                       .integer("threads", so.threads)
                       .done());
  j.str("uncertainty_source", sigma_name);
  j.integer("windows_run", windows_run).integer("scale_anchors", pipe.scale_anchors());
  j.integer("gn_edges_accepted", pipe.gn_edges_accepted()).integer("loops", pipe.loops_accepted());
  j.str("loop_closure", loop_source).integer("loop_candidates", static_cast<int>(pipe.loops().size()));
  j.raw("loop_list", LoopListJson(pipe, stamps));
  j.num("seconds", secs).num("fps", n / std::max(secs, 1e-9));
  j.num("backbone_ms_per_frame", b_sum / n).num("correction_ms_per_frame", c_sum / n);
  j.num("correction_overhead", b_sum > 0 ? c_sum / b_sum : 0.0);
  j.integer("session_bytes", session->memory_bytes()).integer("peak_rss_bytes", PeakRssBytes());
  HtmlReportInput html{"run", {{"model", model_path}, {"uncertainty", sigma_name}}, stamps, {}, {}, &thumbs};
  if (!gt.poses.empty()) {
    auto ate = [&](Stage s) { return AteSim3(stamps, pipe.Trajectory(s), gt, 1.0).rmse; };
    html.gt = MatchGroundTruth(stamps, gt);
    html.ate = {{"raw", ate(Stage::raw)},
                {"+ GN only", ate(Stage::gn)},
                {"+ scale only", ate(Stage::scale)},
                {"full", ate(Stage::full)}};
    j.num("ate_raw_sim3", ate(Stage::raw))
        .num("ate_gn_sim3", ate(Stage::gn))
        .num("ate_scale_sim3", ate(Stage::scale));
    j.num("ate_sim3", ate(Stage::full));
  }
  j.raw("pipeline", PipelineJson(pipe));
  const std::string summary = j.done();
  j.raw("per_frame", JsonArray(timing));
  if (Status st = out.Write("report.json", j.done() + "\n"); !st.ok()) return Fail("run", st);
  if (Status st = WriteReportHtml(out, pipe, html); !st.ok()) return Fail("run", st);
  if (json) {
    std::printf("%s\n", summary.c_str());
    return 0;
  }
  std::printf("streamed %d frames (%dx%d, n=%d k=%d N=%d, %s, %d threads) in %.1f s (%.2f fps)\n", n,
              session->width(), session->height(), so.scale_frames, so.window, so.keyframe_interval,
              precision_name(so.precision), so.threads, secs, n / std::max(secs, 1e-9));
  std::printf("  uncertainty: %s; %d of %d GN edges accepted; %d windows -> %d scale anchors\n", sigma_name,
              pipe.gn_edges_accepted(), pipe.gn_edges_run(), windows_run, pipe.scale_anchors());
  if (loop_closure)
    std::printf("  loop closure (%s): %d of %zu candidates accepted\n", loop_source.c_str(),
                pipe.loops_accepted(), pipe.loops().size());
  std::printf("  backbone %.1f ms/frame, correction %.2f ms/frame (%.1f %% overhead); outputs in %s\n",
              b_sum / n, c_sum / n, b_sum > 0 ? 100.0 * c_sum / b_sum : 0.0, out_dir.c_str());
  return 0;
}

const cli::Command kCmd{"run", "the online SURE-Map loop on a folder of images with a .surew model", RunRun};

}  // namespace
}  // namespace sure::app
