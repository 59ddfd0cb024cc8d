#include "apps/suremap/bench/bench_sweep.h"

#include <cstdio>
#include <ctime>

#include "apps/suremap/bench/bench_util.h"
#include "kernels/gemm/gemm_kernels.h"
#include "kernels/tuning.h"
#include "surecore/io/atomic_file.h"

namespace sure::app {
namespace {
using namespace sure::kernels;

struct Shape {
  int m, n, k;
};

// The aggregator's linear layers at one 518 × 294 frame (783 tokens): qkv, fc1, fc2, proj.
const std::vector<Shape> kShapes = {
    {783, 3072, 1024}, {783, 4096, 1024}, {783, 1024, 4096}, {783, 1024, 1024}};

struct Problem {
  Shape s;
  std::vector<float> x, y;
  PackedMatrix w;
};

std::vector<Problem> make_problems(const GemmVariant& v) {
  std::vector<Problem> out;
  for (const Shape& s : kShapes) {
    Problem p{s, RandomNormal(size_t(s.m) * s.k, 1, 1.f), std::vector<float>(size_t(s.m) * s.n), {}};
    const auto w = RandomNormal(size_t(s.n) * s.k, 2, 0.03f);
    p.w = PackedMatrix::pack(w.data(), s.k, s.n, s.k, v.type, v.panel);
    out.push_back(std::move(p));
  }
  return out;
}

// Summed median seconds of the shapes at every thread count.
double score(const GemmVariant& v, GemmBlocking b, std::vector<Problem>& ps, const std::vector<int>& threads,
             bool quick) {
  double total = 0;
  for (Problem& p : ps)
    for (int t : threads)
      total += TimeIt([&] { gemm_with(v, b, p.s.m, p.x.data(), p.s.k, p.w, p.y.data(), p.s.n, {}, t); },
                      quick ? 2 : 3, quick ? 0.05 : 0.2)
                   .median_s;
  return total;
}

std::vector<int> multiples(int unit, std::initializer_list<int> factors, int limit) {
  std::vector<int> out;
  for (int f : factors)
    if (unit * f <= limit) out.push_back(unit * f);
  return out;
}

// One coordinate (kc, mc or nc) over its candidates, the others held; keeps the best.
void sweep_field(const GemmVariant& v, int GemmBlocking::*field, const char* name,
                 const std::vector<int>& cands, GemmBlocking* best, double* best_s, std::vector<Problem>& ps,
                 const std::vector<int>& threads, bool quick) {
  for (int c : cands) {
    GemmBlocking b = *best;
    b.*field = c;
    if (b.*field == (*best).*field && *best_s > 0) continue;
    const double s = score(v, b, ps, threads, quick);
    std::printf("  %-28s %s=%-5d %8.2f ms%s\n", v.info.name, name, c, s * 1e3, s < *best_s ? "  *" : "");
    std::fflush(stdout);
    if (s < *best_s) *best_s = s, *best = b;
  }
}

GemmBlocking sweep_variant(const GemmVariant& v, const std::vector<int>& threads, bool quick) {
  std::vector<Problem> ps = make_problems(v);
  GemmBlocking best = gemm_blocking(v);
  double best_s = score(v, best, ps, threads, quick);
  const double start_s = best_s;
  std::printf("%s: start kc=%d mc=%d nc=%d %.2f ms\n", v.info.name, best.kc, best.mc, best.nc, best_s * 1e3);
  sweep_field(v, &GemmBlocking::kc, "kc", {128, 192, 256, 320, 384, 512, 768, 1024}, &best, &best_s, ps,
              threads, quick);
  sweep_field(v, &GemmBlocking::mc, "mc", multiples(v.mr, {2, 4, 6, 8, 12, 16, 24, 32}, 4096), &best, &best_s,
              ps, threads, quick);
  sweep_field(v, &GemmBlocking::nc, "nc", multiples(v.panel, {2, 4, 8, 16, 32, 64}, 8192), &best, &best_s, ps,
              threads, quick);
  std::printf("%s: best kc=%d mc=%d nc=%d %.2f ms (%.2fx the start)\n", v.info.name, best.kc, best.mc,
              best.nc, best_s * 1e3, start_s / best_s);
  return best;
}

}  // namespace

int RunBlockingSweep(const std::vector<int>& threads, bool quick, const std::string& out) {
  const std::time_t now = std::time(nullptr);
  char date[32];
  std::strftime(date, sizeof date, "%Y-%m-%d", std::gmtime(&now));
  std::string text = "# suremap bench kernels --sweep on " + CpuModelName() + ", " + date + ", threads";
  for (int t : threads) text += " " + std::to_string(t);
  text += "\n";
  for (const GemmVariant& v : gemm_variants()) {
    if (v.info.isa == Isa::scalar || !runnable(v.info)) continue;
    text += tuning_line(v, sweep_variant(v, threads, quick)) + "\n";
  }
  std::printf("\n%s", text.c_str());
  if (out.empty()) return 0;
  if (core::Status st = core::WriteFileAtomic(out, text); !st.ok()) {
    std::fprintf(stderr, "suremap bench kernels: %s\n", st.message().c_str());
    return 1;
  }
  std::printf("wrote %s (load it with SURE_TUNING=%s)\n", out.c_str(), out.c_str());
  return 0;
}

}  // namespace sure::app
