// suremap bench kernels: GFLOP/s of our kernels on the model's real shapes at 1 and 2 threads, the FMA peak
// measured in the same run, and OpenBLAS sgemm side by side on the same shapes when libopenblas is installed
// (loaded with dlopen: a benchmark-only comparison, never a product dependency).
#include <dlfcn.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <functional>
#include <random>
#include <string>
#include <vector>

#include "apps/command.h"
#include "apps/suremap/cli_util.h"
#include "kernels/attention/attention.h"
#include "kernels/conv/conv.h"
#include "kernels/cpu.h"
#include "kernels/gemm/gemm.h"
#include "kernels/peak/peak.h"

namespace {
using namespace sure::kernels;

struct Timing {
  double min_s, median_s, max_s;
};

// Runs fn until both `reps` runs and `min_seconds` are reached (after one warm-up run).
Timing time_it(const std::function<void()>& fn, int reps, double min_seconds) {
  fn();
  std::vector<double> t;
  const auto start = std::chrono::steady_clock::now();
  while (int(t.size()) < reps ||
         std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count() < min_seconds) {
    const auto t0 = std::chrono::steady_clock::now();
    fn();
    t.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
    if (t.size() >= 200) break;
  }
  std::sort(t.begin(), t.end());
  return {t.front(), t[t.size() / 2], t.back()};
}

// OpenBLAS through dlopen. OPENBLAS_CORETYPE / OPENBLAS_L2_SIZE are cleared before loading: this machine sets
// a slower override for older OpenBLAS builds, and OpenBLAS reads them once when it is loaded.
struct OpenBlas {
  using Sgemm = void (*)(int, int, int, int, int, int, float, const float*, int, const float*, int, float,
                         float*, int);
  using SetThreads = void (*)(int);
  Sgemm sgemm = nullptr;
  SetThreads set_threads = nullptr;
  const char* core = nullptr;
  OpenBlas() {
#if !defined(SURE_STATIC_BUILD)
    unsetenv("OPENBLAS_CORETYPE");
    unsetenv("OPENBLAS_L2_SIZE");
    for (const char* name : {"libopenblas.so.0", "libopenblas.so"}) {
      if (void* h = dlopen(name, RTLD_NOW | RTLD_LOCAL)) {
        sgemm = reinterpret_cast<Sgemm>(dlsym(h, "cblas_sgemm"));
        set_threads = reinterpret_cast<SetThreads>(dlsym(h, "openblas_set_num_threads"));
        if (auto corename = reinterpret_cast<char* (*)()>(dlsym(h, "openblas_get_corename")))
          core = corename();
        break;
      }
    }
#endif
  }
  bool ok() const {
    return sgemm && set_threads;
  }
};

struct Row {
  std::string op, shape;
  int threads;
  double gflops, openblas_gflops;  // openblas < 0: not measured
  Timing t;
};

std::vector<float> randn(size_t n, uint32_t seed, float scale) {
  std::mt19937 rng(seed);
  std::normal_distribution<float> d(0.f, scale);
  std::vector<float> v(n);
  for (auto& x : v) x = d(rng);
  return v;
}

int run(int argc, char** argv) {
  sure::cli::Args args(argc, argv);
  if (args.flag("help")) {
    std::printf(
        "usage: suremap bench kernels [--quick] [--json] [--threads 1,2]\n"
        "  GEMM (fp32, bf16), fused attention and 3x3 conv GFLOP/s on LingBot-Map's shapes at 1 and 2 "
        "threads,\n"
        "  the fp32 FMA peak measured in the same run, and OpenBLAS sgemm side by side when installed.\n"
        "  --quick   fewer shapes and repetitions (about a minute)\n"
        "  --json    print one JSON object {isa, peak_gflops_per_core, openblas, results: [...]}\n"
        "  SURE_ISA=scalar|avx2|avx512 forces the kernel level.\n");
    return 0;
  }
  const bool quick = args.flag("quick"), json = args.flag("json");
  std::vector<int> thread_list;  // --threads 1,2 (default): the thread counts of every row
  if (!sure::app::ParseIntList(args.get("threads", "1,2"), 1, 256, &thread_list) || thread_list.empty()) {
    std::fprintf(stderr, "suremap bench kernels: --threads expects a list like 1,2\n");
    return 2;
  }
  if (std::string err = args.leftover(); !err.empty()) {
    std::fprintf(stderr, "suremap bench kernels: %s\n", err.c_str());
    return 2;
  }
  const int reps = quick ? 2 : 5;
  const double min_s = quick ? 0.15 : 0.6;
  OpenBlas blas;
  const double peak = measure_fma_peak_gflops(quick ? 0.3 : 1.0);
  const double peak2 = measure_fma_peak_gflops_threads(quick ? 0.3 : 1.0, 2);
  auto peak_at = [&](int t) { return t >= 2 ? peak2 : peak; };
  if (!json)
    std::printf("isa %s%s | fp32 FMA peak (measured) %.1f GFLOP/s on 1 thread, %.1f on 2 | OpenBLAS %s\n",
                isa_name(active_isa()), bf16_native() ? "+bf16" : "", peak, peak2,
                blas.ok() ? (blas.core ? blas.core : "yes") : "not found");
  std::vector<Row> rows;
  auto report = [&](Row r) {
    if (!json) {
      std::printf("%-15s %-22s t=%d  %8.1f GFLOP/s", r.op.c_str(), r.shape.c_str(), r.threads, r.gflops);
      if (r.openblas_gflops > 0)
        std::printf("  openblas %8.1f  ratio %.2f", r.openblas_gflops, r.gflops / r.openblas_gflops);
      std::printf("  (%.1f%% of peak; ms min/med/max %.2f/%.2f/%.2f)\n", 100 * r.gflops / peak_at(r.threads),
                  r.t.min_s * 1e3, r.t.median_s * 1e3, r.t.max_s * 1e3);
      std::fflush(stdout);
    }
    rows.push_back(std::move(r));
  };

  // GEMM: token counts M x (K -> N) linear layers of the model.
  const std::vector<int> ms = quick ? std::vector<int>{783} : std::vector<int>{783, 1005, 8 * 783};
  const std::vector<std::pair<int, int>> kn = {{1024, 3072}, {1024, 1024}, {1024, 4096},
                                               {4096, 1024}, {2048, 6144}, {2048, 8192}};
  for (int m : ms)
    for (auto [k, n] : kn) {
      auto x = randn(size_t(m) * k, 1, 1.f), w = randn(size_t(n) * k, 2, 0.03f);
      std::vector<float> y(size_t(m) * n);
      const PackedMatrix pf = PackedMatrix::pack(w.data(), k, n, k, WType::f32);
      const PackedMatrix pb = PackedMatrix::pack(w.data(), k, n, k, WType::bf16);
      const double flops = 2.0 * m * n * k;
      const std::string shape = std::to_string(m) + "x" + std::to_string(n) + "x" + std::to_string(k);
      for (int t : thread_list) {
        Timing tf = time_it([&] { gemm(m, x.data(), k, pf, y.data(), n, {}, t); }, reps, min_s);
        double ob = -1;
        if (blas.ok()) {
          blas.set_threads(t);
          // Row-major Y = X · Wᵀ with W [N, K]: CblasRowMajor=101, NoTrans=111, Trans=112.
          Timing tb = time_it(
              [&] { blas.sgemm(101, 111, 112, m, n, k, 1.f, x.data(), k, w.data(), k, 0.f, y.data(), n); },
              reps, min_s);
          ob = flops / tb.median_s * 1e-9;
        }
        report({"gemm_f32", shape, t, flops / tf.median_s * 1e-9, ob, tf});
        Timing tb16 = time_it([&] { gemm(m, x.data(), k, pb, y.data(), n, {}, t); }, reps, min_s);
        report({"gemm_bf16", shape, t, flops / tb16.median_s * 1e-9, -1, tb16});
      }
    }

  // Fused attention: q = 783 tokens, 16 heads x 64, over kv in {1, 8, 72} frames of 783 tokens.
  const int nq = 783, heads = 16, hd = 64, dim = heads * hd;
  const std::vector<int> kv_frames = quick ? std::vector<int>{1, 8} : std::vector<int>{1, 8, 72};
  auto q = randn(size_t(nq) * dim, 3, 1.f);
  for (int f : kv_frames) {
    const int64_t nk = int64_t(f) * 783;
    auto kf = randn(size_t(nk) * dim, 4, 1.f), vf = randn(size_t(nk) * dim, 5, 1.f);
    std::vector<uint16_t> kb(kf.size()), vb(vf.size());
    for (size_t i = 0; i < kf.size(); ++i) kb[i] = f32_to_bf16(kf[i]), vb[i] = f32_to_bf16(vf[i]);
    std::vector<float> out(size_t(nq) * dim);
    const double flops = 4.0 * nq * nk * hd * heads;
    const std::string shape = "q" + std::to_string(nq) + "_kv" + std::to_string(nk) + "_h16x64";
    for (int t : thread_list)
      for (KvType kt : {KvType::f32, KvType::bf16}) {
        KvSegment seg = kt == KvType::f32 ? KvSegment{kf.data(), vf.data(), nk, dim}
                                          : KvSegment{kb.data(), vb.data(), nk, dim};
        AttentionArgs a{};
        a.q = q.data();
        a.q_ld = dim;
        a.nq = nq;
        a.heads = heads;
        a.head_dim = hd;
        a.segments = &seg;
        a.nseg = 1;
        a.kv_type = kt;
        a.scale = 0.125f;
        a.mask = nullptr;
        a.out = out.data();
        a.out_ld = dim;
        Timing ta = time_it([&] { attention(a, t); }, quick ? 1 : 3, min_s);
        report({kt == KvType::f32 ? "attention_f32" : "attention_bf16", shape, t, flops / ta.median_s * 1e-9,
                -1, ta});
        if (kt == KvType::bf16 && bf16_native()) {  // the bf16 sessions' global attention: QKᵀ in vdpbf16ps
          a.bf16_dot = true;
          Timing td = time_it([&] { attention(a, t); }, quick ? 1 : 3, min_s);
          report({"attention_bf16dot", shape, t, flops / td.median_s * 1e-9, -1, td});
        }
      }
  }

  // 3x3 conv 256 -> 256 at 108 x 148 (the DPT head's largest refinement stage at 518x294).
  {
    const int h = 108, w = 148, c = 256;
    auto x = randn(size_t(h) * w * c, 6, 1.f), wt = randn(size_t(c) * c * 9, 7, 0.02f), b = randn(c, 8, 0.1f);
    std::vector<float> y(size_t(h) * w * c);
    const Conv2d conv = pack_conv2d(wt.data(), b.data(), c, c, 3, 3, 1, 1, WType::f32);
    const double flops = 2.0 * h * w * c * c * 9;
    for (int t : thread_list) {
      Timing tc = time_it([&] { conv2d(conv, x.data(), h, w, y.data(), Act::none, t); }, reps, min_s);
      report({"conv3x3_f32", "256x256_108x148", t, flops / tc.median_s * 1e-9, -1, tc});
    }
  }

  if (json) {
    std::printf(
        "{\"isa\":\"%s\",\"bf16_native\":%s,\"peak_gflops_per_core\":%.2f,\"openblas\":%s,\"results\":[",
        isa_name(active_isa()), bf16_native() ? "true" : "false", peak, blas.ok() ? "true" : "false");
    for (size_t i = 0; i < rows.size(); ++i) {
      const Row& r = rows[i];
      std::printf("%s{\"op\":\"%s\",\"shape\":\"%s\",\"threads\":%d,\"gflops\":%.2f", i ? "," : "",
                  r.op.c_str(), r.shape.c_str(), r.threads, r.gflops);
      if (r.openblas_gflops > 0) std::printf(",\"openblas_gflops\":%.2f", r.openblas_gflops);
      std::printf(",\"ms_min\":%.3f,\"ms_median\":%.3f,\"ms_max\":%.3f}", r.t.min_s * 1e3, r.t.median_s * 1e3,
                  r.t.max_s * 1e3);
    }
    std::printf("]}\n");
  }
  return 0;
}

const sure::cli::Command kCmd{"bench kernels", "GFLOP/s of GEMM, attention and conv vs peak and OpenBLAS",
                              run};

}  // namespace
