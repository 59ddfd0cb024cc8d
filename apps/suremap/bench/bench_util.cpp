#include "apps/suremap/bench/bench_util.h"

#include <dlfcn.h>

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <fstream>
#include <random>

namespace sure::app {

Timing TimeIt(const std::function<void()>& fn, int reps, double min_seconds) {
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

std::vector<float> RandomNormal(size_t n, uint32_t seed, float scale) {
  std::mt19937 rng(seed);
  std::normal_distribution<float> d(0.f, scale);
  std::vector<float> v(n);
  for (auto& x : v) x = d(rng);
  return v;
}

OpenBlas::OpenBlas(const char* coretype) {
#if !defined(SURE_STATIC_BUILD)
  if (coretype)
    setenv("OPENBLAS_CORETYPE", coretype, 1);
  else
    unsetenv("OPENBLAS_CORETYPE");
  unsetenv("OPENBLAS_L2_SIZE");
  for (const char* name : {"libopenblas.so.0", "libopenblas.so"}) {
    if (void* h = dlopen(name, RTLD_NOW | RTLD_LOCAL)) {
      sgemm = reinterpret_cast<Sgemm>(dlsym(h, "cblas_sgemm"));
      set_threads = reinterpret_cast<SetThreads>(dlsym(h, "openblas_set_num_threads"));
      if (auto corename = reinterpret_cast<char* (*)()>(dlsym(h, "openblas_get_corename"))) core = corename();
      break;
    }
  }
#else
  (void)coretype;
#endif
}

void OpenBlas::gemm(int m, int n, int k, const float* x, const float* w, float* y, int threads) const {
  set_threads(threads);
  // CblasRowMajor = 101, CblasNoTrans = 111, CblasTrans = 112.
  sgemm(101, 111, 112, m, n, k, 1.f, x, k, w, k, 0.f, y, n);
}

std::string CpuModelName() {
  std::ifstream in("/proc/cpuinfo");
  std::string line;
  while (std::getline(in, line))
    if (line.rfind("model name", 0) == 0) {
      const size_t colon = line.find(':');
      if (colon != std::string::npos) return line.substr(line.find_first_not_of(' ', colon + 1));
    }
  return "unknown CPU";
}

}  // namespace sure::app
