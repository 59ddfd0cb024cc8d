// suremap bench kernels: GFLOP/s of every runnable kernel variant of the registry (kernels/registry.h) on
// LingBot-Map's real shapes at 1 and 2 threads, the FMA peak measured in the same run, and OpenBLAS sgemm
// side by side on the same shapes when libopenblas is installed. --sweep times candidate GEMM blockings
// instead and prints the best as a tuning file (kernels/tuning.h).
#include <algorithm>
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

#include "apps/command.h"
#include "apps/suremap/bench/bench_sweep.h"
#include "apps/suremap/bench/bench_util.h"
#include "apps/suremap/common/cli_util.h"
#include "kernels/activation/activation.h"
#include "kernels/activation/activation_kernels.h"
#include "kernels/attention/attention.h"
#include "kernels/attention/attention_kernels.h"
#include "kernels/conv/conv.h"
#include "kernels/cpu.h"
#include "kernels/gemm/gemm.h"
#include "kernels/gemm/gemm_kernels.h"
#include "kernels/gemm/q8_block.h"
#include "kernels/math/vmath_arrays.h"
#include "kernels/norm/norm.h"
#include "kernels/norm/norm_kernels.h"
#include "kernels/peak/peak.h"
#include "kernels/registry.h"
#include "kernels/resample/resample.h"
#include "kernels/resample/resample_kernels.h"
#include "kernels/rope/rope.h"
#include "kernels/rope/rope_kernels.h"
#include "kernels/tuning.h"

namespace {
using namespace sure::kernels;
using sure::app::OpenBlas;
using sure::app::RandomNormal;
using sure::app::TimeIt;
using sure::app::Timing;

struct Row {
  std::string op, variant, shape;
  int threads;
  double gflops, openblas_gflops;  // openblas < 0: not measured
  Timing t;
  double gbps = -1;  // memory-bound kernels: bytes read + written per second (gflops then 0)
};

struct Bench {
  bool quick = false, json = false;
  std::vector<int> threads;
  std::string only;  // comma-separated families to run (gemm, attention, conv, memory); empty: all
  int reps = 5;
  double min_s = 0.6, peak = 0, peak2 = 0;
  const OpenBlas* blas = nullptr;
  std::vector<Row> rows;

  double peak_at(int t) const { return t >= 2 ? peak2 : peak; }
  bool runs(const std::string& family) const {
    return only.empty() || ("," + only + ",").find("," + family + ",") != std::string::npos;
  }
  void report(Row r) {
    if (!json && r.gbps >= 0) {
      std::printf("%-15s %-30s %-22s t=%d %7.1f GB/s  (ms min/med/max %.3f/%.3f/%.3f)\n", r.op.c_str(),
                  r.variant.c_str(), r.shape.c_str(), r.threads, r.gbps, r.t.min_s * 1e3, r.t.median_s * 1e3,
                  r.t.max_s * 1e3);
    } else if (!json) {
      std::printf("%-15s %-30s %-22s t=%d %7.1f GFLOP/s", r.op.c_str(), r.variant.c_str(), r.shape.c_str(),
                  r.threads, r.gflops);
      if (r.openblas_gflops > 0)
        std::printf("  openblas %7.1f  ratio %.2f", r.openblas_gflops, r.gflops / r.openblas_gflops);
      std::printf("  (%.1f%% of peak; ms min/med/max %.2f/%.2f/%.2f)\n", 100 * r.gflops / peak_at(r.threads),
                  r.t.min_s * 1e3, r.t.median_s * 1e3, r.t.max_s * 1e3);
      std::fflush(stdout);
    }
    rows.push_back(std::move(r));
  }
};

// The SIMD variants of a family that run here (the scalar references are the tests' oracle, not benchmarked).
template <class V>
std::vector<const V*> simd_variants(std::span<const V> table) {
  std::vector<const V*> out;
  for (const V& v : table)
    if (v.info.isa != Isa::scalar && runnable(v.info)) out.push_back(&v);
  return out;
}

std::string shape_name(int m, int n, int k) {
  return std::to_string(m) + "x" + std::to_string(n) + "x" + std::to_string(k);
}

// GEMM: token counts M × (K -> N) linear layers of the model, every runnable variant, OpenBLAS beside fp32.
void bench_gemm(Bench& b) {
  const std::vector<int> ms = b.quick ? std::vector<int>{783} : std::vector<int>{783, 1005, 8 * 783};
  const std::vector<std::pair<int, int>> kn = {{1024, 3072}, {1024, 1024}, {1024, 4096},
                                               {4096, 1024}, {2048, 6144}, {2048, 8192}};
  const auto variants = simd_variants(gemm_variants());
  for (int m : ms)
    for (auto [k, n] : kn) {
      auto x = RandomNormal(size_t(m) * k, 1, 1.f), w = RandomNormal(size_t(n) * k, 2, 0.03f);
      std::vector<float> y(size_t(m) * n);
      const double flops = 2.0 * m * n * k;
      for (const GemmVariant* v : variants) {
        const PackedMatrix pw = PackedMatrix::pack(w.data(), k, n, k, v->type, v->panel);
        const bool f32 = v->type == WType::f32;
        const char* op = f32 ? "gemm_f32" : v->type == WType::bf16 ? "gemm_bf16" : "gemm_q8";
        for (int t : b.threads) {
          const GemmBlocking blk = gemm_blocking(*v);
          Timing tv =
              TimeIt([&] { gemm_with(*v, blk, m, x.data(), k, pw, y.data(), n, {}, t); }, b.reps, b.min_s);
          double ob = -1;
          if (f32 && b.blas->ok())
            ob = flops /
                 TimeIt([&] { b.blas->gemm(m, n, k, x.data(), w.data(), y.data(), t); }, b.reps, b.min_s)
                     .median_s *
                 1e-9;
          b.report({op, v->info.name, shape_name(m, n, k), t, flops / tv.median_s * 1e-9, ob, tv});
        }
      }
    }
}

// q8 K/V rows of n tokens × heads × hd (kernels/attention/attention.h): per token and head, quantize_q8.
std::vector<int8_t> q8_rows(const std::vector<float>& x, int64_t n, int heads, int hd) {
  const int64_t ld = kv_row_bytes(KvType::q8, heads, hd);
  std::vector<int8_t> rows(size_t(n * ld));
  for (int64_t t = 0; t < n; ++t)
    for (int h = 0; h < heads; ++h) {
      const float s = quantize_q8(x.data() + (t * heads + h) * hd, hd, rows.data() + t * ld + h * hd);
      std::memcpy(rows.data() + t * ld + heads * hd + 4 * h, &s, 4);
    }
  return rows;
}

// Fused attention: q = 783 tokens, 16 heads × 64, over kv in {1, 8, 72} frames of 783 tokens; every runnable
// variant with fp32, bf16 and q8 K/V (and the bf16 dot-product form where a variant has it).
void bench_attention(Bench& b) {
  const int nq = 783, heads = 16, hd = 64, dim = heads * hd;
  const std::vector<int> kv_frames = b.quick ? std::vector<int>{1, 8} : std::vector<int>{1, 8, 72};
  auto q = RandomNormal(size_t(nq) * dim, 3, 1.f);
  std::vector<float> out(size_t(nq) * dim);
  for (int f : kv_frames) {
    const int64_t nk = int64_t(f) * 783;
    auto kf = RandomNormal(size_t(nk) * dim, 4, 1.f), vf = RandomNormal(size_t(nk) * dim, 5, 1.f);
    std::vector<uint16_t> kb(kf.size()), vb(vf.size());
    f32_to_bf16_n(kf.data(), kb.data(), int64_t(kf.size()));
    f32_to_bf16_n(vf.data(), vb.data(), int64_t(vf.size()));
    const std::vector<int8_t> k8 = q8_rows(kf, nk, heads, hd), v8 = q8_rows(vf, nk, heads, hd);
    const int64_t ld8 = kv_row_bytes(KvType::q8, heads, hd);
    const double flops = 4.0 * nq * nk * hd * heads;
    const std::string shape = "q" + std::to_string(nq) + "_kv" + std::to_string(nk) + "_h16x64";
    for (const AttentionVariant* v : simd_variants(attention_variants()))
      for (KvType kt : {KvType::f32, KvType::bf16, KvType::q8})
        for (bool dot : {false, true}) {
          const KvSegment seg = kt == KvType::f32    ? KvSegment{kf.data(), vf.data(), nk, dim}
                                : kt == KvType::bf16 ? KvSegment{kb.data(), vb.data(), nk, dim}
                                                     : KvSegment{k8.data(), v8.data(), nk, ld8};
          AttentionArgs a{q.data(), dim, nq, heads, hd, &seg, 1, kt, 0.125f, nullptr, out.data(), dim, dot};
          if (!v->accepts(a) || (dot && !(kt == KvType::bf16 && v->dot == AttnDot::bf16))) continue;
          const char* op = dot                  ? "attention_bf16dot"
                           : kt == KvType::f32  ? "attention_f32"
                           : kt == KvType::bf16 ? "attention_bf16"
                                                : "attention_q8";
          for (int t : b.threads) {
            ScopedVariant force(v->info.name);
            Timing ta = TimeIt([&] { attention(a, t); }, b.quick ? 1 : 3, b.min_s);
            b.report({op, v->info.name, shape, t, flops / ta.median_s * 1e-9, -1, ta});
          }
        }
  }
}

// 3×3 conv 256 -> 256 at 108 × 148 (the DPT head's largest refinement stage at 518 × 294), GEMM-lowered
// onto the fp32 variant the active level selects.
void bench_conv(Bench& b) {
  const int h = 108, w = 148, c = 256;
  auto x = RandomNormal(size_t(h) * w * c, 6, 1.f), wt = RandomNormal(size_t(c) * c * 9, 7, 0.02f),
       bias = RandomNormal(c, 8, 0.1f);
  std::vector<float> y(size_t(h) * w * c);
  const Conv2d conv = pack_conv2d(wt.data(), bias.data(), c, c, 3, 3, 1, 1, WType::f32);
  const double flops = 2.0 * h * w * c * c * 9;
  const GemmVariant* v =
      select_variant(gemm_variants(), [&](const GemmVariant& g) { return gemm_accepts(g, conv.w); });
  for (int t : b.threads) {
    Timing tc = TimeIt([&] { conv2d(conv, x.data(), h, w, y.data(), Act::none, t); }, b.reps, b.min_s);
    b.report({"conv3x3_f32", v->info.name, "256x256_108x148", t, flops / tc.median_s * 1e-9, -1, tc});
  }
}

// The memory-bound families (one function per variant): layer norm, GELU, RoPE and the bilinear resize on
// the model's sizes, every runnable SIMD variant, in GB/s of data read and written.
template <class Fn, class Call>
void bench_bandwidth(Bench& b, const char* op, std::span<const FnVariant<Fn>> table, const std::string& shape,
                     double bytes, bool threaded, const Call& call) {
  for (const FnVariant<Fn>* v : simd_variants(table))
    for (int t : b.threads) {
      if (!threaded && t != b.threads.front()) continue;  // a single-threaded operator: one row
      ScopedVariant force(v->info.name);
      Timing tm = TimeIt([&] { call(t); }, b.reps, b.min_s / 4);
      Row r{op, v->info.name, shape, t, 0, -1, tm};
      r.gbps = bytes / tm.median_s * 1e-9;
      b.report(r);
    }
}

void bench_memory_bound(Bench& b) {
  const int tokens = 783, dim = 1024, hidden = 4096;
  auto x = RandomNormal(size_t(tokens) * hidden, 9, 1.f), y = x;
  auto g = RandomNormal(dim, 10, 1.f), be = RandomNormal(dim, 11, 1.f);
  bench_bandwidth(b, "layernorm", layernorm_variants(), "783x1024", 8.0 * tokens * dim, true, [&](int t) {
    layernorm(tokens, dim, x.data(), dim, g.data(), be.data(), 1e-6f, y.data(), dim, t);
  });
  bench_bandwidth(b, "gelu", activation_variants(), "783x4096", 8.0 * tokens * hidden, false,
                  [&](int) { activate(Act::gelu, y.data(), int64_t(tokens) * hidden); });
  auto cs = RandomNormal(size_t(tokens) * 32, 12, 1.f), sn = RandomNormal(size_t(tokens) * 32, 13, 1.f);
  bench_bandwidth(b, "rope_2d", rope_rotate_half_2d_variants(), "783x16x64", 8.0 * tokens * dim, false,
                  [&](int) { rope_rotate_half_2d(y.data(), tokens, 16, 64, dim, cs.data(), sn.data()); });
  const int h = 37, w = 53, c = 256, oh = 148, ow = 212;  // a DPT fusion upsampling (x4)
  std::vector<float> up(size_t(oh) * ow * c);
  bench_bandwidth(b, "bilinear", bilinear_row_variants(), "37x53->148x212x256", 4.0 * (h * w + oh * ow) * c,
                  true,
                  [&](int t) { resize_bilinear_align_corners(x.data(), h, w, c, up.data(), oh, ow, t); });
}

// Every variant of every family with how it runs here (kernels/registry.h: native, emulated, none).
struct VariantRun {
  const char* name;
  Execution how;
};
template <class V>
void add_runs(std::span<const V> table, std::vector<VariantRun>* out) {
  for (const V& v : table) out->push_back({v.info.name, execution(v.info)});
}
std::vector<VariantRun> variant_runs() {
  std::vector<VariantRun> out;
  add_runs(gemm_variants(), &out);
  add_runs(attention_variants(), &out);
  add_runs(layernorm_variants(), &out);
  add_runs(softmax_variants(), &out);
  add_runs(activation_variants(), &out);
  add_runs(rope_rotate_half_2d_variants(), &out);
  add_runs(rope_interleaved_variants(), &out);
  add_runs(bilinear_row_variants(), &out);
  add_runs(vmath_map_variants(), &out);
  return out;
}

void print_variant_runs() {
  for (Execution how : {Execution::native, Execution::emulated, Execution::none}) {
    std::string names;
    for (const VariantRun& r : variant_runs())
      if (r.how == how) names += (names.empty() ? "" : " ") + std::string(r.name);
    std::printf("variants %s: %s\n", execution_name(how), names.empty() ? "-" : names.c_str());
  }
}

// Either VNNI form (the zmm or the VEX ymm vpdpbusd), as the header line and the JSON's "vnni" report it.
bool has_vnni() {
  return cpu_features().avx512_vnni || cpu_features().avx_vnni;
}

void print_json(const Bench& b, const char* cpu_model) {
  std::printf(
      "{\"cpu\":\"%s\",\"isa\":\"%s\",\"bf16_native\":%s,\"vnni\":%s,\"peak_gflops_per_core\":%.2f,"
      "\"peak_gflops_2_threads\":%.2f,\"openblas\":%s,\"openblas_core\":\"%s\",\"emulated\":%s,\"variants\":"
      "[",
      cpu_model, isa_name(active_isa()), bf16_native() ? "true" : "false", has_vnni() ? "true" : "false",
      b.peak, b.peak2, b.blas->ok() ? "true" : "false", b.blas->core.c_str(),
      x86_emulated() ? "true" : "false");
  const auto runs = variant_runs();
  for (size_t i = 0; i < runs.size(); ++i)
    std::printf("%s{\"name\":\"%s\",\"execution\":\"%s\"}", i ? "," : "", runs[i].name,
                execution_name(runs[i].how));
  std::printf("],\"results\":[");
  for (size_t i = 0; i < b.rows.size(); ++i) {
    const Row& r = b.rows[i];
    std::printf("%s{\"op\":\"%s\",\"variant\":\"%s\",\"shape\":\"%s\",\"threads\":%d,\"gflops\":%.2f",
                i ? "," : "", r.op.c_str(), r.variant.c_str(), r.shape.c_str(), r.threads, r.gflops);
    if (r.gbps >= 0) std::printf(",\"gbps\":%.2f", r.gbps);
    if (r.openblas_gflops > 0) std::printf(",\"openblas_gflops\":%.2f", r.openblas_gflops);
    std::printf(",\"ms_min\":%.3f,\"ms_median\":%.3f,\"ms_max\":%.3f}", r.t.min_s * 1e3, r.t.median_s * 1e3,
                r.t.max_s * 1e3);
  }
  std::printf("]}\n");
}

// --only: a comma-separated list of known family names (empty: all).
bool valid_families(const std::string& list) {
  if (list.empty()) return true;
  size_t start = 0;
  while (start <= list.size()) {
    const size_t end = std::min(list.find(',', start), list.size());
    const std::string f = list.substr(start, end - start);
    if (f != "gemm" && f != "attention" && f != "conv" && f != "memory") return false;
    start = end + 1;
  }
  return true;
}

void print_help() {
  std::printf(
      "usage: suremap bench kernels [--quick] [--json] [--threads 1,2] [--only LIST] [--sweep [--sweep-out "
      "FILE]]\n"
      "  Every SIMD variant of the kernel registry that runs here (GEMM fp32, bf16 and q8, fused "
      "attention),\n"
      "  the 3x3 conv, in GFLOP/s on LingBot-Map's shapes at each thread count (layer norm, GELU, RoPE and\n"
      "  the bilinear resize in GB/s), the fp32 FMA peak measured\n"
      "  in the same run, and OpenBLAS sgemm side by side when installed (its native kernels; with\n"
      "  SURE_ISA=avx2 on an AVX-512 CPU, its Haswell AVX2 kernels, so both AVX2 paths are compared).\n"
      "  --quick       fewer shapes and repetitions (about a minute)\n"
      "  --only LIST   run only these families: gemm,attention,conv,memory\n"
      "  --json        one JSON object {cpu, isa, vnni, peak_gflops_per_core, openblas_core, emulated,\n"
      "                variants: [{name, execution: native|emulated|none}], results: [...]}\n"
      "  --sweep       time candidate blockings (kc, mc, nc) of each GEMM variant on the model's shapes\n"
      "                and print the best as a tuning file; load it with SURE_TUNING=FILE\n"
      "  --sweep-out FILE  also write that tuning file\n"
      "  SURE_ISA=scalar|avx2|avx512 forces the kernel level; SURE_KERNELS=NAME,... forces variants.\n");
}

int run(int argc, char** argv) {
  sure::cli::Args args(argc, argv);
  if (args.flag("help")) return print_help(), 0;
  Bench b;
  b.quick = args.flag("quick");
  b.json = args.flag("json");
  b.only = args.get("only", "");
  if (!valid_families(b.only))
    return sure::app::UsageError("bench kernels", "--only expects families from gemm,attention,conv,memory");
  const bool sweep = args.flag("sweep");
  const std::string sweep_out = args.get("sweep-out", "");
  if (!sure::app::ParseIntList(args.get("threads", "1,2"), 1, 256, &b.threads) || b.threads.empty())
    return sure::app::UsageError("bench kernels", "--threads expects a list like 1,2");
  if (std::string err = args.leftover(); !err.empty()) return sure::app::UsageError("bench kernels", err);
  if (!sweep_out.empty() && !sweep)
    return sure::app::UsageError("bench kernels", "--sweep-out needs --sweep");
  if (sweep) return sure::app::RunBlockingSweep(b.threads, b.quick, sweep_out);
  b.reps = b.quick ? 2 : 5;
  b.min_s = b.quick ? 0.15 : 0.6;
  // On an AVX-512 CPU forced down to AVX2, OpenBLAS runs its AVX2 (Haswell) kernels too.
  const bool avx2_on_avx512 = active_isa() == Isa::avx2 && cpu_features().avx512;
  const OpenBlas blas(avx2_on_avx512 ? "Haswell" : nullptr);
  b.blas = &blas;
  b.peak = measure_fma_peak_gflops(b.quick ? 0.3 : 1.0);
  b.peak2 = measure_fma_peak_gflops_threads(b.quick ? 0.3 : 1.0, 2);
  const std::string cpu = sure::app::CpuModelName();
  if (!b.json)
    std::printf(
        "cpu %s | isa %s%s%s | vnni %s | fp32 FMA peak (measured) %.1f GFLOP/s on 1 thread, %.1f on 2 | "
        "OpenBLAS %s\n",
        cpu.c_str(), isa_name(active_isa()), bf16_native() ? "+bf16" : "",
        x86_emulated() ? " (AVX-512, BF16 and VNNI emulated)" : "", has_vnni() ? "yes" : "no", b.peak,
        b.peak2, blas.ok() ? (blas.core.empty() ? "yes" : blas.core.c_str()) : "not found");
  if (!b.json) print_variant_runs();
  if (b.runs("gemm")) bench_gemm(b);
  if (b.runs("attention")) bench_attention(b);
  if (b.runs("conv")) bench_conv(b);
  if (b.runs("memory")) bench_memory_bound(b);
  if (b.json) print_json(b, cpu.c_str());
  return 0;
}

const sure::cli::Command kCmd{"bench kernels",
                              "GFLOP/s of every kernel variant vs peak and OpenBLAS; --sweep", run};

}  // namespace
