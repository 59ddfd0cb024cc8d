// suremap infer: stream a folder of images through the LingBot-Map runtime and dump the per-frame outputs as
// a safetensors file of float32 tensors named as in the golden cases
// (../shared/golden/*/expected.safetensors).
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include "apps/command.h"
#include "apps/signals.h"
#include "apps/suremap/common/cli_util.h"
#include "apps/suremap/sources/source_backbone.h"
#include "kernels/parallel.h"
#include "runtime/image/preprocess.h"
#include "runtime/network/model.h"
#include "runtime/stream/session.h"
#include "runtime/stream/window.h"
#include "surecore/io/atomic_file.h"

namespace sure {
namespace {

constexpr const char* kHelp =
    "usage: suremap infer --model M.surew --frames DIR --dump OUT.safetensors [options]\n"
    "  Streams the .jpg/.jpeg/.png images of DIR (sorted by name; or a list file as for run) and writes "
    "float32 tensors pose_enc [S,9], depth [S,H,W],\n"
    "  depth_conf [S,H,W], c2w [S,3,4], intrinsics [S,3,3] (+ sigma_logvar [S,2,H,W] with an uncertainty "
    "head,\n"
    "  + window_* with --full-window).\n"
    "  --width W               model input width (crop mode, default 518)\n"
    "  --scale-frames n        scale frames (the KV cache's first frames, kept; run jointly in phase 1;\n"
    "                          default 8)\n"
    "  --kv-window k           KV window: cached frames kept whole besides the scale frames (default 64;\n"
    "                          old spelling --window still accepted)\n"
    "  --kv-keyframe-interval N  every N-th streamed frame is cached (default 1; old spelling\n"
    "                          --keyframe-interval still accepted)\n"
    "  --full-window i,j,...   also run a full-attention window over these 0-based frame positions\n"
    "  --precision fp32|bf16|q8  weights and KV cache (default fp32; bf16: matrices bf16, camera head\n"
    "                          fp32; q8: int8 linear layers and KV caches, camera head bf16 but its\n"
    "                          MLPs int8; docs/precision.md)\n"
    "  --kv-dtype f32|bf16|q8  the KV cache's storage instead of the precision's (accuracy studies)\n"
    "  --threads T             worker threads (default: all)\n"
    "  --max-pixels N          refuse images above N pixels, from their header (default 50000000)\n";

struct Tensor {
  std::string name;
  std::vector<int64_t> shape;
  std::vector<float> data;
};

Status write_safetensors(const std::string& path, const std::vector<Tensor>& tensors) {
  std::ostringstream h;
  h << "{";
  int64_t offset = 0;
  for (size_t i = 0; i < tensors.size(); ++i) {
    const Tensor& t = tensors[i];
    const int64_t bytes = static_cast<int64_t>(t.data.size()) * 4;
    h << (i ? "," : "") << "\"" << t.name << "\":{\"dtype\":\"F32\",\"shape\":[";
    for (size_t d = 0; d < t.shape.size(); ++d) h << (d ? "," : "") << t.shape[d];
    h << "],\"data_offsets\":[" << offset << "," << offset + bytes << "]}";
    offset += bytes;
  }
  h << "}";
  std::string header = h.str();
  while (header.size() % 8 != 0) header.push_back(' ');
  const std::string tmp = core::TempPath(path);
  cli::register_temp(tmp);  // removed if a signal ends us while writing
  struct Unregister {
    const std::string& p;
    ~Unregister() { cli::unregister_temp(p); }
  } unregister{tmp};
  {
    std::ofstream f(tmp, std::ios::binary | std::ios::trunc);
    if (!f) return Status::Error("cannot write " + tmp);
    const uint64_t n = header.size();
    unsigned char len[8];
    for (int b = 0; b < 8; ++b) len[b] = static_cast<unsigned char>(n >> (8 * b));
    f.write(reinterpret_cast<const char*>(len), 8);
    f.write(header.data(), static_cast<std::streamsize>(header.size()));
    for (const Tensor& t : tensors)
      f.write(reinterpret_cast<const char*>(t.data.data()), static_cast<std::streamsize>(t.data.size() * 4));
    f.flush();
    if (!f) {
      f.close();
      std::filesystem::remove(tmp);
      return Status::Error("write failed: " + tmp);
    }
  }
  std::error_code ec;
  std::filesystem::rename(tmp, path, ec);
  if (ec) {
    std::filesystem::remove(tmp);
    return Status::Error("cannot rename " + tmp + " to " + path + ": " + ec.message());
  }
  return Status::Ok();
}

// Appends pose_enc, depth, depth_conf, c2w, intrinsics (and sigma_logvar) of `frames` under `prefix`.
void add_outputs(const std::string& prefix, const std::vector<FrameOutput>& frames, int h, int w, bool sigma,
                 std::vector<Tensor>* out) {
  const int64_t S = static_cast<int64_t>(frames.size()), hw = static_cast<int64_t>(h) * w;
  Tensor pose{prefix + "pose_enc", {S, 9}, {}}, depth{prefix + "depth", {S, h, w}, {}},
      conf{prefix + "depth_conf", {S, h, w}, {}}, c2w{prefix + "c2w", {S, 3, 4}, {}},
      K{prefix + "intrinsics", {S, 3, 3}, {}}, sig{prefix + "sigma_logvar", {S, 2, h, w}, {}};
  for (const FrameOutput& f : frames) {
    pose.data.insert(pose.data.end(), f.pose_enc.begin(), f.pose_enc.end());
    depth.data.insert(depth.data.end(), f.depth.begin(), f.depth.end());
    conf.data.insert(conf.data.end(), f.depth_conf.begin(), f.depth_conf.end());
    c2w.data.insert(c2w.data.end(), f.c2w.begin(), f.c2w.end());
    K.data.insert(K.data.end(), f.K.begin(), f.K.end());
    if (sigma) {
      if (f.sigma_logvar.empty())
        sig.data.insert(sig.data.end(), 2 * hw, 0.0f);
      else
        sig.data.insert(sig.data.end(), f.sigma_logvar.begin(), f.sigma_logvar.end());
    }
  }
  for (Tensor* t : {&pose, &depth, &conf, &c2w, &K}) out->push_back(std::move(*t));
  if (sigma) out->push_back(std::move(sig));
}

int fail(const Status& st) {
  std::fprintf(stderr, "suremap infer: %s\n", st.message().c_str());
  return 1;
}

// Bad input (the frames, the model): one line, exit 2.
int bad_input(const Status& st) {
  std::fprintf(stderr, "suremap infer: %s\n", st.message().c_str());
  return 2;
}

int usage_error(const std::string& msg) {
  std::fprintf(stderr, "suremap infer: %s (see --help)\n", msg.c_str());
  return 2;
}

int run_infer(int argc, char** argv) {
  cli::Args args(argc, argv);
  if (args.flag("help")) {
    std::fputs(kHelp, stdout);
    return 0;
  }
  const std::string model_path = args.get("model"), dir = args.get("frames"), dump = args.get("dump");
  const std::string width_s = args.get("width", "518"), n_s = args.get("scale-frames", "8"),
                    k_s = app::GetRenamed(args, "kv-window", "window", "64"),
                    kf_s = app::GetRenamed(args, "kv-keyframe-interval", "keyframe-interval", "1"),
                    win_s = args.get("full-window"), prec_s = args.get("precision", "fp32"),
                    kv_s = args.get("kv-dtype"),
                    thr_s = args.get("threads", std::to_string(kernels::max_threads()));
  if (!app::ReadMaxPixels(args)) return usage_error("--max-pixels must be a positive integer");
  if (const std::string left = args.leftover(); !left.empty()) return usage_error(left);
  if (model_path.empty() || dir.empty() || dump.empty())
    return usage_error("--model, --frames and --dump are required");
  if (Status st = app::CheckOutputFile(dump, "--dump"); !st.ok()) return bad_input(st);
  SessionOptions so;
  int width = 0;
  if (!app::ParseInt(width_s, 14, 1 << 24, &width)) return usage_error("--width must be an integer >= 14");
  if (!app::ParseInt(n_s, 1, 1 << 24, &so.scale_frames))
    return usage_error("--scale-frames must be an integer >= 1");
  if (!app::ParseInt(k_s, 1, 1 << 24, &so.window)) return usage_error("--kv-window must be an integer >= 1");
  if (!app::ParseInt(kf_s, 1, 1 << 24, &so.keyframe_interval))
    return usage_error("--kv-keyframe-interval must be an integer >= 1");
  if (!app::ParseInt(thr_s, 1, 1024, &so.threads))
    return usage_error("--threads must be an integer in [1, 1024]");
  if (!parse_precision(prec_s, &so.precision)) return usage_error("--precision must be fp32, bf16 or q8");
  if (!kv_s.empty() && !parse_kv_type(kv_s, &so.kv_type.emplace()))
    return usage_error("--kv-dtype must be f32, bf16 or q8");
  std::vector<int> window;
  if (!win_s.empty() && !app::ParseIntList(win_s, 0, 1 << 24, &window))
    return usage_error("--full-window takes 0-based frame positions i,j,...");

  // The frames: as `run` takes them (the .jpg/.jpeg/.png files of DIR sorted by name, or a list file).
  std::vector<std::string> files;
  if (Status st = app::ListImages(dir, &files); !st.ok()) return bad_input(st);
  for (int v : window)
    if (v >= static_cast<int>(files.size()))
      return bad_input(Status::Error(
          strformat("--full-window position %d, but %s holds %zu frames", v, dir.c_str(), files.size())));

  std::unique_ptr<Model> model;
  if (Status st = Model::open(model_path, so.precision, &model); !st.ok()) return bad_input(st);
  if (const std::string warn = model->weights().warning(); !warn.empty())
    std::fprintf(stderr, "suremap infer: warning: %s\n", warn.c_str());
  PreprocessOptions po;
  po.width = width;
  po.patch_size = model->arch().patch_size;
  StreamPreprocessor pre(po);
  std::unique_ptr<StreamingSession> session;
  std::vector<FrameOutput> outputs;
  std::vector<ImageU8> window_images(window.size());
  const auto t0 = std::chrono::steady_clock::now();
  for (size_t i = 0; i < files.size(); ++i) {
    ImageU8 img;
    if (Status st = pre.load_and_process(files[i], &img); !st.ok()) return bad_input(st);
    if (!session)
      if (Status st = StreamingSession::create(*model, img.height, img.width, so, &session); !st.ok())
        return fail(st);
    for (size_t w = 0; w < window.size(); ++w)
      if (window[w] == static_cast<int>(i)) window_images[w] = img;
    if (Status st = session->push(img, &outputs); !st.ok())
      return session->model_fault() ? bad_input(st) : fail(st);  // non-finite outputs: a corrupt model
  }
  if (Status st = session->finish(&outputs); !st.ok())
    return session->model_fault() ? bad_input(st) : fail(st);
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::sort(outputs.begin(), outputs.end(),
            [](const FrameOutput& a, const FrameOutput& b) { return a.index < b.index; });
  std::printf(
      "streamed %zu frames (%dx%d, n=%d k=%d N=%d, %s, %d threads) in %.2f s; session memory %.1f MB "
      "(KV cache %.1f MB reserved)\n",
      outputs.size(), session->width(), session->height(), so.scale_frames, so.window, so.keyframe_interval,
      precision_name(so.precision), so.threads, secs, session->memory_bytes() / 1e6,
      session->kv_cache_bytes() / 1e6);

  const bool sigma = model->sigma_head() != nullptr;
  std::vector<Tensor> tensors;
  add_outputs("", outputs, session->height(), session->width(), sigma, &tensors);
  if (!window.empty()) {
    std::vector<const ImageU8*> frames;
    for (const ImageU8& im : window_images) frames.push_back(&im);
    WindowOptions wo;
    wo.threads = so.threads;
    wo.precision = so.precision;
    std::vector<FrameOutput> wout;
    if (Status st = run_window(*model, frames, wo, &wout); !st.ok()) return fail(st);
    add_outputs("window_", wout, session->height(), session->width(), false, &tensors);
  }
  if (Status st = write_safetensors(dump, tensors); !st.ok()) return fail(st);
  std::printf("wrote %s\n", dump.c_str());
  return 0;
}

const cli::Command kCmd{"infer", "stream a folder of images through LingBot-Map and dump the outputs",
                        run_infer};

}  // namespace
}  // namespace sure
