// suremap bench model: streams synthetic frames through a model file (e.g. `surew random` at the official
// size) and reports seconds per frame, the FLOPs of every layer (the kernels' counter: GEMMs incl.
// convolutions, and attention), the fraction of the FMA peak measured in the same run, KV-cache bytes and
// peak RSS.
#include <sys/resource.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <string>
#include <vector>

#include "apps/command.h"
#include "apps/suremap/cli_util.h"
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

int run(int argc, char** argv) {
  cli::Args args(argc, argv);
  if (args.flag("help")) {
    std::printf(
        "usage: suremap bench model --model M.surew [--frames F] [--width 518] [--height 294]\n"
        "                           [--scale-frames 8] [--window 8] [--keyframe-interval 1]\n"
        "                           [--precision fp32|bf16] [--threads 2] [--profile] [--json]\n"
        "  Streams F synthetic frames (default n + (k + 1)·N + 2: two frames after every cache slot has\n"
        "  been written once) and prints per frame: seconds, GFLOP counted by the kernels (every GEMM,\n"
        "  convolution and attention), GFLOP/s and the fraction of the fp32 FMA peak measured in this run "
        "at\n"
        "  that thread count; then the steady-state summary, the KV-cache bytes, the session's reserved "
        "bytes\n"
        "  and the peak RSS. Make a full-size random model with `surew random full.surew` (official\n"
        "  architecture).\n"
        "  --profile  also time every kernel call and print, for the median steady frame, each operator's\n"
        "             calls, milliseconds, share of the frame, GFLOP and GFLOP/s; the rest of the frame is\n"
        "             the runtime's own code (copies, cache bookkeeping, small heads) and waiting.\n");
    return 0;
  }
  const std::string model_path = args.get("model");
  int width = 0, height = 0, frames = 0;
  SessionOptions opt;
  const struct {
    const char* flag;
    const char* fallback;
    long lo;
    int* out;
  } ints[] = {{"width", "518", 14, &width},
              {"height", "294", 14, &height},
              {"scale-frames", "8", 1, &opt.scale_frames},
              {"window", "8", 1, &opt.window},
              {"keyframe-interval", "1", 1, &opt.keyframe_interval},
              {"threads", "2", 1, &opt.threads}};
  for (const auto& f : ints)
    if (!app::ParseInt(args.get(f.flag, f.fallback), f.lo, 1 << 24, f.out))
      return app::UsageError("bench model", strformat("--%s must be an integer >= %ld", f.flag, f.lo));
  // Steady state: every cache slot written once (the n anchors, then k + 1 window slots in turn, one per
  // keyframe), so later frames neither grow the cache nor touch fresh pages.
  const int steady_from = opt.scale_frames + (opt.window + 1) * opt.keyframe_interval;
  if (!app::ParseInt(args.get("frames", std::to_string(steady_from + 2)), 1, 1 << 24, &frames))
    return app::UsageError("bench model", "--frames must be an integer >= 1");
  Precision precision;
  if (!parse_precision(args.get("precision", "fp32"), &precision)) {
    std::fprintf(stderr, "suremap bench model: --precision must be fp32 or bf16\n");
    return 2;
  }
  opt.precision = precision;
  const bool json = args.flag("json");
  const bool profile = args.flag("profile");
  if (std::string err = args.leftover(); !err.empty() || model_path.empty()) {
    std::fprintf(stderr, "suremap bench model: %s\n", err.empty() ? "--model is required" : err.c_str());
    return 2;
  }

  const double peak = kernels::measure_fma_peak_gflops_threads(1.0, opt.threads);  // summed over threads
  std::unique_ptr<Model> model;
  if (Status st = Model::open(model_path, precision, &model); !st.ok()) {
    std::fprintf(stderr, "suremap bench model: %s\n", st.message().c_str());
    return 1;
  }
  std::unique_ptr<StreamingSession> session;
  if (Status st = StreamingSession::create(*model, height, width, opt, &session); !st.ok()) {
    std::fprintf(stderr, "suremap bench model: %s\n", st.message().c_str());
    return 1;
  }
  if (!json)
    std::printf(
        "model %s | %s | %dx%d | n=%d k=%d N=%d | threads %d | isa %s | fp32 FMA peak %.1f GFLOP/s at %d "
        "thread(s)\n",
        model_path.c_str(), precision_name(precision), width, height, opt.scale_frames, opt.window,
        opt.keyframe_interval, opt.threads, kernels::isa_name(kernels::active_isa()), peak, opt.threads);
  struct Step {
    int frame;
    double seconds, gflop;
    kernels::OpProfile ops;
  };
  kernels::set_profiling(profile);
  std::vector<Step> steps;
  std::vector<FrameOutput> out;
  for (int i = 0; i < frames; ++i) {
    const ImageU8 img = synthetic_frame(width, height, i);
    const uint64_t f0 = kernels::flops_counted();
    const kernels::OpProfile p0 = kernels::profile_snapshot();
    const auto t0 = std::chrono::steady_clock::now();
    out.clear();
    if (Status st = session->push(img, &out); !st.ok()) {
      std::fprintf(stderr, "suremap bench model: frame %d: %s\n", i, st.message().c_str());
      return 1;
    }
    const double dt = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    const double gf = double(kernels::flops_counted() - f0) * 1e-9;
    if (!out.empty()) steps.push_back({i, dt, gf, kernels::profile_delta(p0, kernels::profile_snapshot())});
    if (!json && !out.empty())
      std::printf("frame %3d%s  %8.3f s  %9.1f GFLOP  %7.1f GFLOP/s  %5.1f%% of peak  kv %.0f MiB in use\n",
                  i, i + 1 == opt.scale_frames ? " (phase 1)" : "", dt, gf, gf / dt, 100 * gf / dt / peak,
                  session->kv_cache_bytes_in_use() / 1048576.0);
    std::fflush(stdout);
  }
  // Steady-state frames (from steady_from), or else the last frame streamed.
  std::vector<Step> steady;
  for (const Step& s : steps)
    if (s.frame >= steady_from) steady.push_back(s);
  if (steady.empty() && !steps.empty()) steady.push_back(steps.back());
  std::sort(steady.begin(), steady.end(), [](const Step& a, const Step& b) { return a.seconds < b.seconds; });
  const Step med = steady.empty() ? Step{-1, 0, 0, {}} : steady[steady.size() / 2];
  const double frac = med.seconds > 0 ? med.gflop / med.seconds / peak : 0;
  if (json) {
    std::printf(
        "{\"precision\":\"%s\",\"width\":%d,\"height\":%d,\"scale_frames\":%d,\"window\":%d,\"threads\":%d,"
        "\"frames\":%d,\"steady_frames\":%zu,\"seconds_per_frame\":%.4f,\"gflop_per_frame\":%.2f,"
        "\"peak_gflops\":%.2f,\"fraction_of_peak\":%.4f,\"kv_cache_bytes\":%lld,"
        "\"kv_cache_bytes_in_use\":%lld,\"session_bytes\":%lld,\"peak_rss_mib\":%.1f}\n",
        precision_name(precision), width, height, opt.scale_frames, opt.window, opt.threads, frames,
        steady.size(), med.seconds, med.gflop, peak, frac, (long long)session->kv_cache_bytes(),
        (long long)session->kv_cache_bytes_in_use(), (long long)session->memory_bytes(), peak_rss_mib());
  } else {
    std::printf(
        "steady state (median of %zu frame(s)): %.3f s/frame, %.1f GFLOP/frame, %.1f GFLOP/s = %.1f%% of the "
        "%d-thread peak\nKV cache %.1f MiB reserved, %.1f MiB in use; session %.1f MiB; peak RSS %.1f MiB\n",
        steady.size(), med.seconds, med.gflop, med.seconds > 0 ? med.gflop / med.seconds : 0, 100 * frac,
        opt.threads, session->kv_cache_bytes() / 1048576.0, session->kv_cache_bytes_in_use() / 1048576.0,
        session->memory_bytes() / 1048576.0, peak_rss_mib());
    if (profile && med.seconds > 0) print_profile(med.frame, med.seconds, med.ops, peak);
  }
  return 0;
}

const cli::Command kCmd{"bench model", "seconds per frame, FLOPs and % of peak of a model file (full size)",
                        run};

}  // namespace
