// suremap bench model: streams synthetic frames through a model file (e.g. `surew random` at the official
// size) and reports seconds per frame, the FLOPs of every layer (the kernels' counter: GEMMs incl.
// convolutions, and attention), the fraction of the FMA peak measured in the same run, KV-cache bytes and
// peak RSS.
#include <sys/resource.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <string>
#include <vector>

#include "apps/command.h"
#include "apps/suremap/common/cli_util.h"
#include "kernels/cpu.h"
#include "kernels/flops.h"
#include "kernels/peak/peak.h"
#include "kernels/profile/profile.h"
#include "runtime/image/image.h"
#include "runtime/network/model.h"
#include "runtime/stream/session.h"

namespace {
using namespace sure;

// A deterministic textured frame (smooth gradients + a checker), different per index.
ImageU8 synthetic_frame(int w, int h, int index) {
  ImageU8 img;
  img.width = w;
  img.height = h;
  img.rgb.resize(size_t(w) * h * 3);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      uint8_t* p = img.rgb.data() + (size_t(y) * w + x) * 3;
      const int xs = x + 3 * index;
      p[0] = uint8_t((xs * 255) / (w + 64));
      p[1] = uint8_t((y * 255) / h);
      p[2] = uint8_t((((xs / 16) + (y / 16)) & 1) ? 200 : 40);
    }
  return img;
}

double peak_rss_mib() {
  rusage ru{};
  getrusage(RUSAGE_SELF, &ru);
  return ru.ru_maxrss / 1024.0;
}

// The resident set now (/proc/self/statm), 0 where there is no /proc.
double rss_mib() {
  long pages = 0, resident = 0;
  if (FILE* f = std::fopen("/proc/self/statm", "r")) {
    if (std::fscanf(f, "%ld %ld", &pages, &resident) != 2) resident = 0;
    std::fclose(f);
  }
  return double(resident) * double(sysconf(_SC_PAGESIZE)) / 1048576.0;
}

// Resident and peak resident set at the points of a run: after the model's load, after the session's
// create(), after the phase-1 step (the n-th frame), at the end; and the load's wall seconds.
struct RssPoints {
  double after_load = 0, after_create = 0, after_phase1 = 0, peak_phase1 = 0;
  double load_seconds = 0;
};

// One frame's kernel time by operator; "runtime" is the frame's time outside the timed kernel calls.
void print_profile(int frame, double seconds, const kernels::OpProfile& ops, double peak) {
  std::printf("profile of frame %d (%.3f s):\n  %-10s %7s %10s %7s %9s %9s %7s\n", frame, seconds, "operator",
              "calls", "ms", "share", "GFLOP", "GFLOP/s", "peak");
  double kernel_s = 0;
  for (int i = 0; i < kernels::kOps; ++i) {
    const kernels::OpTotals& t = ops[i];
    if (t.calls == 0) continue;
    const double s = t.ns * 1e-9, gf = t.flops * 1e-9;
    kernel_s += s;
    std::printf("  %-10s %7llu %10.1f %6.1f%% %9.1f %9.1f", kernels::op_name(static_cast<kernels::Op>(i)),
                (unsigned long long)t.calls, 1e3 * s, 100 * s / seconds, gf, s > 0 ? gf / s : 0);
    if (gf > 0)
      std::printf(" %6.1f%%\n", 100 * gf / s / peak);
    else
      std::printf(" %7s\n", "-");
  }
  std::printf("  %-10s %7s %10.1f %6.1f%%\n", "runtime", "", 1e3 * (seconds - kernel_s),
              100 * (seconds - kernel_s) / seconds);
}

struct BenchArgs {
  std::string model_path;
  int width = 0, height = 0, frames = 0, steady_from = 0;
  SessionOptions opt;
  bool json = false, profile = false;
};

// The options; 0 when they are good, else the exit code of the error already printed.
int ParseBenchArgs(cli::Args& args, BenchArgs* a) {
  a->model_path = args.get("model");
  SessionOptions& opt = a->opt;
  const struct {
    const char* flag;
    const char* old_flag;  // old spelling still accepted
    const char* fallback;
    long lo;
    int* out;
  } ints[] = {{"width", "", "518", 14, &a->width},
              {"height", "", "294", 14, &a->height},
              {"scale-frames", "", "8", 1, &opt.scale_frames},
              {"kv-window", "window", "8", 1, &opt.window},
              {"kv-keyframe-interval", "keyframe-interval", "1", 1, &opt.keyframe_interval},
              {"threads", "", "2", 1, &opt.threads}};
  for (const auto& f : ints) {
    const std::string v =
        *f.old_flag ? app::GetRenamed(args, f.flag, f.old_flag, f.fallback) : args.get(f.flag, f.fallback);
    if (!app::ParseInt(v, f.lo, 1 << 24, f.out))
      return app::UsageError("bench model", strformat("--%s must be an integer >= %ld", f.flag, f.lo));
  }
  // Steady state: every cache slot written once (the n scale frames, then the k window slots in turn, one
  // per keyframe) and the first eviction done, so later frames touch no fresh pages beyond the trajectory
  // memory's 6 tokens and the camera cache's one token a kept frame.
  a->steady_from = opt.scale_frames + opt.window * opt.keyframe_interval + 1;
  if (!app::ParseInt(args.get("frames", std::to_string(a->steady_from + 2)), 1, 1 << 24, &a->frames))
    return app::UsageError("bench model", "--frames must be an integer >= 1");
  if (!parse_precision(args.get("precision", "fp32"), &opt.precision)) {
    std::fprintf(stderr, "suremap bench model: --precision must be fp32, bf16 or q8\n");
    return 2;
  }
  if (const std::string kv = args.get("kv-dtype");
      !kv.empty() && !parse_kv_type(kv, &opt.kv_type.emplace())) {
    std::fprintf(stderr, "suremap bench model: --kv-dtype must be f32, bf16 or q8\n");
    return 2;
  }
  a->json = args.flag("json");
  a->profile = args.flag("profile");
  if (std::string err = args.leftover(); !err.empty() || a->model_path.empty()) {
    std::fprintf(stderr, "suremap bench model: %s\n", err.empty() ? "--model is required" : err.c_str());
    return 2;
  }
  return 0;
}

struct Step {
  int frame;
  double seconds, gflop;
  kernels::OpProfile ops;
};

// Streams the synthetic frames, timing (and counting the FLOPs of) every push that emits output.
Status StreamFrames(const BenchArgs& a, double peak, StreamingSession* session, std::vector<Step>* steps,
                    RssPoints* rss) {
  std::vector<FrameOutput> out;
  for (int i = 0; i < a.frames; ++i) {
    const ImageU8 img = synthetic_frame(a.width, a.height, i);
    const uint64_t f0 = kernels::flops_counted();
    const kernels::OpProfile p0 = kernels::profile_snapshot();
    const auto t0 = std::chrono::steady_clock::now();
    out.clear();
    if (Status st = session->push(img, &out); !st.ok())
      return Status::Error(strformat("frame %d: %s", i, st.message().c_str()));
    const double dt = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    const double gf = double(kernels::flops_counted() - f0) * 1e-9;
    if (!out.empty()) steps->push_back({i, dt, gf, kernels::profile_delta(p0, kernels::profile_snapshot())});
    if (i + 1 == a.opt.scale_frames) {
      rss->after_phase1 = rss_mib();
      rss->peak_phase1 = peak_rss_mib();
    }
    if (!a.json && !out.empty())
      std::printf("frame %3d%s  %8.3f s  %9.1f GFLOP  %7.1f GFLOP/s  %5.1f%% of peak  kv %.0f MiB in use\n",
                  i, i + 1 == a.opt.scale_frames ? " (phase 1)" : "", dt, gf, gf / dt, 100 * gf / dt / peak,
                  session->kv_cache_bytes_in_use() / 1048576.0);
    std::fflush(stdout);
  }
  return Status::Ok();
}

// The steady-state summary (median of the steady frames, or else the last frame streamed), as JSON or text.
void PrintSummary(const BenchArgs& a, double peak, const Model& model, const StreamingSession& session,
                  const std::vector<Step>& steps, const RssPoints& rss) {
  const SessionOptions& opt = a.opt;
  std::vector<Step> steady;
  for (const Step& s : steps)
    if (s.frame >= a.steady_from) steady.push_back(s);
  if (steady.empty() && !steps.empty()) steady.push_back(steps.back());
  std::sort(steady.begin(), steady.end(), [](const Step& x, const Step& y) { return x.seconds < y.seconds; });
  const Step med = steady.empty() ? Step{-1, 0, 0, {}} : steady[steady.size() / 2];
  const double frac = med.seconds > 0 ? med.gflop / med.seconds / peak : 0;
  const SessionMemory m = session.memory();
  if (a.json) {
    std::printf(
        "{\"precision\":\"%s\",\"kv_dtype\":\"%s\",\"width\":%d,\"height\":%d,\"scale_frames\":%d,\"window\":"
        "%d,\"threads\":%d,"
        "\"frames\":%d,\"steady_frames\":%zu,\"seconds_per_frame\":%.4f,\"gflop_per_frame\":%.2f,"
        "\"peak_gflops\":%.2f,\"fraction_of_peak\":%.4f,\"kv_cache_bytes\":%lld,"
        "\"kv_cache_bytes_in_use\":%lld,\"session_bytes\":%lld,\"peak_rss_mib\":%.1f,",
        precision_name(opt.precision), kv_type_name(kv_type_for(opt)), a.width, a.height, opt.scale_frames,
        opt.window, opt.threads, a.frames, steady.size(), med.seconds, med.gflop, peak, frac,
        (long long)session.kv_cache_bytes(), (long long)session.kv_cache_bytes_in_use(),
        (long long)session.memory_bytes(), peak_rss_mib());
    std::printf(
        "\"file_bytes\":%lld,\"packed_weights_bytes\":%lld,\"session\":{\"kv_cache\":%lld,"
        "\"kv_cache_in_use\":%lld,\"camera_cache\":%lld,\"camera_cache_in_use\":%lld,"
        "\"block_scratch\":%lld,\"dino\":%lld,\"aggregator\":%lld,\"camera_head\":%lld,\"dpt\":%lld,"
        "\"sigma\":%lld,\"step\":%lld},\"load_seconds\":%.3f,\"rss_mib\":{\"after_load\":%.1f,\"after_"
        "create\":%.1f,"
        "\"after_phase1\":%.1f,\"peak_after_phase1\":%.1f,\"end\":%.1f}}\n",
        (long long)model.file_bytes(), (long long)model.packed_bytes(), (long long)m.kv_cache,
        (long long)m.kv_cache_in_use, (long long)m.camera_cache, (long long)m.camera_cache_in_use,
        (long long)m.block_scratch, (long long)m.dino, (long long)m.aggregator, (long long)m.camera_head,
        (long long)m.dpt, (long long)m.sigma, (long long)m.step, rss.load_seconds, rss.after_load,
        rss.after_create, rss.after_phase1, rss.peak_phase1, rss_mib());
    return;
  }
  std::printf(
      "steady state (median of %zu frame(s)): %.3f s/frame, %.1f GFLOP/frame, %.1f GFLOP/s = %.1f%% of the "
      "%d-thread peak\nKV cache %.1f MiB reserved, %.1f MiB in use; session %.1f MiB; peak RSS %.1f MiB\n",
      steady.size(), med.seconds, med.gflop, med.seconds > 0 ? med.gflop / med.seconds : 0, 100 * frac,
      opt.threads, session.kv_cache_bytes() / 1048576.0, session.kv_cache_bytes_in_use() / 1048576.0,
      session.memory_bytes() / 1048576.0, peak_rss_mib());
  const double mib = 1048576.0;
  std::printf(
      "memory (MiB): weights packed %.1f (file %.1f); session: KV cache %.1f (%.1f in use), camera cache "
      "%.1f "
      "(%.1f in use), block scratch %.1f, DINO %.1f, aggregator %.1f, camera head %.1f, DPT %.1f, sigma "
      "%.1f, step buffers %.1f\n",
      model.packed_bytes() / mib, model.file_bytes() / mib, m.kv_cache / mib, m.kv_cache_in_use / mib,
      m.camera_cache / mib, m.camera_cache_in_use / mib, m.block_scratch / mib, m.dino / mib,
      m.aggregator / mib, m.camera_head / mib, m.dpt / mib, m.sigma / mib, m.step / mib);
  std::printf(
      "model loaded in %.2f s; RSS (MiB): after load %.1f, after create %.1f, after phase 1 %.1f "
      "(peak %.1f), end %.1f\n",
      rss.load_seconds, rss.after_load, rss.after_create, rss.after_phase1, rss.peak_phase1, rss_mib());
  if (a.profile && med.seconds > 0) print_profile(med.frame, med.seconds, med.ops, peak);
}

int run(int argc, char** argv) {
  cli::Args args(argc, argv);
  if (args.flag("help")) {
    std::printf(
        "usage: suremap bench model --model M.surew [--frames F] [--width 518] [--height 294]\n"
        "                           [--scale-frames 8] [--kv-window 8] [--kv-keyframe-interval 1]\n"
        "                           [--precision fp32|bf16|q8] [--kv-dtype f32|bf16|q8] [--threads 2]\n"
        "                           [--profile] [--json]\n"
        "  Streams F synthetic frames (default n + k·N + 3: two frames after every cache slot has been\n"
        "  written once and the first frame evicted) and prints per frame: seconds, GFLOP counted by the "
        "kernels (every GEMM,\n"
        "  convolution and attention), GFLOP/s and the fraction of the fp32 FMA peak measured in this run "
        "at\n"
        "  that thread count; then the steady-state summary, the KV-cache bytes, the session's reserved "
        "bytes\n"
        "  and the peak RSS; then the weights' packed and file bytes, the session's bytes by part, the "
        "load's\n"
        "  seconds (checksums included) and the resident set after the load, after create, after phase 1 "
        "and\n"
        "  at the end (--json: file_bytes, packed_weights_bytes, session{...}, load_seconds, rss_mib{...}). "
        "Make a full-size random model with\n"
        "  `surew random full.surew` (official architecture).\n"
        "  --profile  also time every kernel call and print, for the median steady frame, each operator's\n"
        "             calls, milliseconds, share of the frame, GFLOP and GFLOP/s; the rest of the frame is\n"
        "             the runtime's own code (copies, cache bookkeeping, small heads) and waiting.\n"
        "  --window and --keyframe-interval (old spellings of --kv-window, --kv-keyframe-interval) still "
        "work.\n");
    return 0;
  }
  BenchArgs a;
  if (const int rc = ParseBenchArgs(args, &a); rc != 0) return rc;
  const SessionOptions& opt = a.opt;
  std::unique_ptr<Model> model;
  const auto t0 = std::chrono::steady_clock::now();
  if (Status st = Model::open(a.model_path, opt.precision, &model); !st.ok())
    return app::BadInput("bench model", st);
  RssPoints rss;
  rss.load_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  rss.after_load = rss_mib();
  const double peak = kernels::measure_fma_peak_gflops_threads(1.0, opt.threads);  // summed over threads
  std::unique_ptr<StreamingSession> session;
  if (Status st = StreamingSession::create(*model, a.height, a.width, opt, &session); !st.ok()) {
    std::fprintf(stderr, "suremap bench model: %s\n", st.message().c_str());
    return 1;
  }
  rss.after_create = rss_mib();
  if (!a.json)
    std::printf(
        "model %s | %s | %dx%d | n=%d k=%d N=%d | threads %d | isa %s | fp32 FMA peak %.1f GFLOP/s at %d "
        "thread(s)\n",
        a.model_path.c_str(), precision_name(opt.precision), a.width, a.height, opt.scale_frames, opt.window,
        opt.keyframe_interval, opt.threads, kernels::isa_name(kernels::active_isa()), peak, opt.threads);
  kernels::set_profiling(a.profile);
  std::vector<Step> steps;
  if (Status st = StreamFrames(a, peak, session.get(), &steps, &rss); !st.ok()) {
    std::fprintf(stderr, "suremap bench model: %s\n", st.message().c_str());
    return 1;
  }
  PrintSummary(a, peak, *model, *session, steps, rss);
  return 0;
}

const cli::Command kCmd{"bench model", "seconds per frame, FLOPs and % of peak of a model file (full size)",
                        run};

}  // namespace
