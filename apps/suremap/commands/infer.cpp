// suremap infer: stream images (a folder, a list, a y4m file or stdin) through the LingBot-Map runtime's
// stream (runtime/stream/windowed_stream.h: windowed restarts past --kv-max-frames kept frames) and dump the
// per-frame outputs as a safetensors file of float32 tensors named as in the golden cases
// (../shared/golden/*/expected.safetensors).
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include "apps/command.h"
#include "apps/signals.h"
#include "apps/suremap/common/cli_util.h"
#include "apps/suremap/sources/frame_reader.h"
#include "apps/suremap/sources/kv_keyframes.h"
#include "kernels/parallel.h"
#include "runtime/image/preprocess.h"
#include "runtime/network/model.h"
#include "runtime/stream/window.h"
#include "runtime/stream/windowed_stream.h"
#include "surecore/io/atomic_file.h"

namespace sure {
namespace {

constexpr const char* kHelp =
    "usage: suremap infer --model M.surew --frames DIR|LIST|FILE.y4m|- --dump OUT.safetensors [options]\n"
    "  Streams the frames (as run takes them: the .jpg/.jpeg/.png images of DIR sorted by name, a list\n"
    "  file, a y4m file or a y4m stream on stdin) and writes float32 tensors pose_enc [S,9], depth [S,H,W],\n"
    "  depth_conf [S,H,W], c2w [S,3,4], intrinsics [S,3,3] (+ sigma_logvar [S,2,H,W] with an uncertainty "
    "head,\n"
    "  + window_* with --full-window). Past a windowed restart c2w and depth are aligned to the stream,\n"
    "  pose_enc is the new session's own.\n"
    "  --width W               model input width (crop mode, default 518)\n"
    "  --scale-frames n        scale frames (the KV cache's first frames, kept; run jointly in phase 1;\n"
    "                          default 8)\n"
    "  --kv-window k           KV window: cached frames kept whole besides the scale frames (default 64;\n"
    "                          old spelling --window still accepted)\n"
    "  --kv-keyframe-interval auto|N  which streamed frames are cached (default 1; old spelling\n"
    "                          --keyframe-interval still accepted): N = every N-th; auto = as for run\n"
    "  --kv-max-frames M       kept frames per session (default 1024); past it a windowed restart, as for\n"
    "                          run\n"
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

// pose_enc, depth, depth_conf, c2w, intrinsics (and sigma_logvar) under `prefix`, one frame appended at a time
// (the stream's outputs are not kept besides).
class FrameTensors {
 public:
  FrameTensors(const std::string& prefix, int h, int w, bool sigma) : hw_(static_cast<int64_t>(h) * w) {
    t_ = {{prefix + "pose_enc", {0, 9}, {}},
          {prefix + "depth", {0, h, w}, {}},
          {prefix + "depth_conf", {0, h, w}, {}},
          {prefix + "c2w", {0, 3, 4}, {}},
          {prefix + "intrinsics", {0, 3, 3}, {}}};
    if (sigma) t_.push_back({prefix + "sigma_logvar", {0, 2, h, w}, {}});
  }
  void append(const FrameOutput& f) {
    const auto add = [](Tensor& t, const auto& v) { t.data.insert(t.data.end(), v.begin(), v.end()); };
    add(t_[0], f.pose_enc), add(t_[1], f.depth), add(t_[2], f.depth_conf), add(t_[3], f.c2w), add(t_[4], f.K);
    if (t_.size() > 5) {
      if (f.sigma_logvar.empty())
        t_[5].data.insert(t_[5].data.end(), 2 * hw_, 0.0f);
      else
        add(t_[5], f.sigma_logvar);
    }
    ++frames_;
  }
  int64_t frames() const { return frames_; }
  void move_to(std::vector<Tensor>* out) {
    for (Tensor& t : t_) {
      t.shape[0] = frames_;
      out->push_back(std::move(t));
    }
  }

 private:
  int64_t hw_, frames_ = 0;
  std::vector<Tensor> t_;
};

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

struct InferArgs {
  std::string model_path, frames, dump;
  int width = 0;
  int kf_interval = 1;  // 0: auto (kv_keyframes.h)
  SessionOptions so;
  std::vector<int> window;
};

// The options; 0 when they are good, else the exit code of the usage error already printed.
int parse_infer_args(cli::Args& args, InferArgs* a) {
  a->model_path = args.get("model");
  a->frames = args.get("frames");
  a->dump = args.get("dump");
  const std::string width_s = args.get("width", "518"), n_s = args.get("scale-frames", "8"),
                    k_s = app::GetRenamed(args, "kv-window", "window", "64"),
                    kf_s = app::GetRenamed(args, "kv-keyframe-interval", "keyframe-interval", "1"),
                    max_s = args.get("kv-max-frames", "1024"), win_s = args.get("full-window"),
                    prec_s = args.get("precision", "fp32"), kv_s = args.get("kv-dtype"),
                    thr_s = args.get("threads", std::to_string(kernels::max_threads()));
  if (!app::ReadMaxPixels(args)) return usage_error("--max-pixels must be a positive integer");
  if (const std::string left = args.leftover(); !left.empty()) return usage_error(left);
  if (a->model_path.empty() || a->frames.empty() || a->dump.empty())
    return usage_error("--model, --frames and --dump are required");
  SessionOptions& so = a->so;
  if (!app::ParseInt(width_s, 14, 1 << 24, &a->width)) return usage_error("--width must be an integer >= 14");
  if (!app::ParseInt(n_s, 1, 1 << 24, &so.scale_frames))
    return usage_error("--scale-frames must be an integer >= 1");
  if (!app::ParseInt(k_s, 1, 1 << 24, &so.window)) return usage_error("--kv-window must be an integer >= 1");
  if (kf_s == "auto")
    a->kf_interval = 0;
  else if (!app::ParseInt(kf_s, 1, 1 << 24, &a->kf_interval))
    return usage_error("--kv-keyframe-interval must be auto or an integer >= 1");
  if (!app::ParseInt(max_s, 2, 1024, &so.max_frames) || so.max_frames <= so.scale_frames)
    return usage_error("--kv-max-frames must be an integer in [scale frames + 1, 1024]");
  if (!app::ParseInt(thr_s, 1, 1024, &so.threads))
    return usage_error("--threads must be an integer in [1, 1024]");
  if (!parse_precision(prec_s, &so.precision)) return usage_error("--precision must be fp32, bf16 or q8");
  if (!kv_s.empty() && !parse_kv_type(kv_s, &so.kv_type.emplace()))
    return usage_error("--kv-dtype must be f32, bf16 or q8");
  if (args.has("full-window") && !app::ParseIntList(win_s, 0, 1 << 24, &a->window))
    return usage_error("--full-window takes distinct 0-based frame positions i,j,...");
  return 0;
}

// A --full-window position the input does not reach: bad input (checked before streaming when the length is
// known, after it otherwise).
Status check_window(const InferArgs& a, int frames) {
  for (int v : a.window)
    if (v >= frames)
      return Status::Error(
          strformat("--full-window position %d, but %s holds %d frames", v, a.frames.c_str(), frames));
  return Status::Ok();
}

struct Streamed {
  std::unique_ptr<WindowedStream> stream;
  std::optional<FrameTensors> dump;
  std::vector<ImageU8> window_images;
  bool input_fault = false;  // a failed status is the input's (or the model file's) fault
};

// Every frame of `reader` through a WindowedStream, the KV keyframes chosen by `keyframer`.
Status stream_frames(const Model& model, const InferArgs& a, app::FrameReader* reader,
                     app::KvKeyframer* keyframer, Streamed* s) {
  PreprocessOptions po;
  po.width = a.width;
  po.patch_size = model.arch().patch_size;
  StreamPreprocessor pre(po);
  s->window_images.resize(a.window.size());
  for (int pos = 0;; ++pos) {
    ImageU8 raw, img;
    int number = 0;
    std::string name;
    bool end = false;
    s->input_fault = true;
    SURE_RETURN_IF_ERROR(reader->Next(&raw, &number, &name, &end));
    if (end && !s->stream) return Status::Error("no frames in " + a.frames);
    if (end) break;
    SURE_RETURN_IF_ERROR(pre.process(raw, name, &img));
    s->input_fault = false;
    if (!s->stream) {
      SURE_RETURN_IF_ERROR(WindowedStream::create(model, img.height, img.width, a.so, &s->stream));
      s->dump.emplace("", img.height, img.width, model.sigma_head() != nullptr);
    }
    for (size_t w = 0; w < a.window.size(); ++w)
      if (a.window[w] == pos) s->window_images[w] = img;
    std::vector<FrameOutput> outs;
    Status st = s->stream->push(img, &outs, keyframer->Next(pos));
    s->input_fault = s->stream->model_fault();
    SURE_RETURN_IF_ERROR(st);
    for (const FrameOutput& f : outs) {
      keyframer->Observe(f, img.width, img.height);
      s->dump->append(f);
    }
  }
  std::vector<FrameOutput> outs;
  Status st = s->stream->finish(&outs);
  s->input_fault = s->stream->model_fault();
  for (const FrameOutput& f : outs) s->dump->append(f);
  return st;
}

int run_infer(int argc, char** argv) {
  cli::Args args(argc, argv);
  if (args.flag("help")) {
    std::fputs(kHelp, stdout);
    return 0;
  }
  InferArgs a;
  if (const int rc = parse_infer_args(args, &a); rc != 0) return rc;
  if (Status st = app::CheckOutputFile(a.dump, "--dump"); !st.ok()) return bad_input(st);
  std::unique_ptr<app::FrameReader> reader;
  if (Status st = app::OpenFrameReader(a.frames, false, &reader); !st.ok()) return bad_input(st);
  if (reader->frames() >= 0)
    if (Status st = check_window(a, reader->frames()); !st.ok()) return bad_input(st);
  std::unique_ptr<Model> model;
  if (Status st = Model::open(a.model_path, a.so.precision, &model); !st.ok()) return bad_input(st);
  if (const std::string warn = model->weights().warning(); !warn.empty())
    std::fprintf(stderr, "suremap infer: warning: %s\n", warn.c_str());
  app::KvKeyframer keyframer(a.kf_interval, reader->frames());
  a.so.keyframe_interval = keyframer.session_interval();
  Streamed s;
  const auto t0 = std::chrono::steady_clock::now();
  if (Status st = stream_frames(*model, a, reader.get(), &keyframer, &s); !st.ok())
    return s.input_fault ? bad_input(st) : fail(st);
  if (Status st = check_window(a, static_cast<int>(s.dump->frames())); !st.ok()) return bad_input(st);
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const WindowedStream& ws = *s.stream;
  std::printf(
      "streamed %lld frames (%dx%d, n=%d k=%d N=%d (%s), %s, %d threads) in %.2f s; %zu restarts; session "
      "memory %.1f MB (KV cache %.1f MB reserved)\n",
      static_cast<long long>(s.dump->frames()), ws.width(), ws.height(), a.so.scale_frames, a.so.window,
      a.so.keyframe_interval, keyframer.rule().c_str(), precision_name(a.so.precision), a.so.threads, secs,
      ws.restarts().size(), ws.memory_bytes() / 1e6, ws.kv_cache_bytes() / 1e6);

  std::vector<Tensor> tensors;
  s.dump->move_to(&tensors);
  if (!a.window.empty()) {
    std::vector<const ImageU8*> frames;
    for (const ImageU8& im : s.window_images) frames.push_back(&im);
    WindowOptions wo;
    wo.threads = a.so.threads;
    wo.precision = a.so.precision;
    std::vector<FrameOutput> wout;
    if (Status st = run_window(*model, frames, wo, &wout); !st.ok()) return fail(st);
    FrameTensors wt("window_", ws.height(), ws.width(), false);
    for (const FrameOutput& f : wout) wt.append(f);
    wt.move_to(&tensors);
  }
  if (Status st = write_safetensors(a.dump, tensors); !st.ok()) return fail(st);
  std::printf("wrote %s\n", a.dump.c_str());
  return 0;
}

const cli::Command kCmd{"infer", "stream images through LingBot-Map and dump the outputs", run_infer};

}  // namespace
}  // namespace sure
