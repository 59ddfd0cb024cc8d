#include "kernels/cpu.h"

#include <atomic>
#include <cstdio>
#include <cstdlib>
#include <cstring>

namespace sure::kernels {
namespace {

constexpr Isa kAllIsas[] = {Isa::scalar, Isa::avx2, Isa::avx512, Isa::neon};

bool compiled_in(Isa isa) {
  switch (isa) {
    case Isa::scalar:
      return true;
    case Isa::avx2:
#if defined(SURE_KERNELS_AVX2)
      return true;
#else
      return false;
#endif
    case Isa::avx512:
#if defined(SURE_KERNELS_AVX512)
      return true;
#else
      return false;
#endif
    case Isa::neon:
#if defined(SURE_KERNELS_NEON)
      return true;
#else
      return false;
#endif
  }
  return false;
}

bool cpu_has(Isa isa) {
  const CpuFeatures& f = cpu_features();
  switch (isa) {
    case Isa::scalar:
      return true;
    case Isa::avx2:
      return f.avx2_fma;
    case Isa::avx512:
      return f.avx512;
    case Isa::neon:
      return f.neon;
  }
  return false;
}

Isa initial_isa() {
  Isa level = best_isa();
  if (const char* env = std::getenv("SURE_ISA"); env && *env) {
    Isa wanted;
    if (!parse_isa(env, &wanted)) {
      std::fprintf(stderr, "sure: ignoring SURE_ISA=%s (expected scalar, avx2, avx512 or neon)\n", env);
    } else if (!isa_available(wanted)) {
      std::fprintf(stderr, "sure: SURE_ISA=%s is not available on this CPU/build; using %s\n", env,
                   isa_name(level));
    } else {
      level = wanted;
    }
  }
  return level;
}

std::atomic<int>& level_slot() {
  static std::atomic<int> slot{static_cast<int>(initial_isa())};
  return slot;
}

}  // namespace

const CpuFeatures& host_cpu_features() {
  static const CpuFeatures f = detail::detect_cpu_features();
  return f;
}

bool x86_emulated() {
#if defined(SURE_KERNELS_AVX512_EMU)
  return true;
#else
  return false;
#endif
}

const CpuFeatures& cpu_features() {
  static const CpuFeatures f = [] {
    CpuFeatures c = host_cpu_features();
    if (x86_emulated() && c.avx2_fma) c.avx512 = c.avx512_bf16 = c.avx512_vnni = c.avx_vnni = true;
    return c;
  }();
  return f;
}

Isa best_isa() {
  Isa best = Isa::scalar;
  for (Isa isa : kAllIsas)
    if (isa_available(isa)) best = isa;  // the levels of the one compiled-in architecture, in order
  return best;
}

bool isa_available(Isa isa) {
  return compiled_in(isa) && cpu_has(isa);
}

Isa active_isa() {
  return static_cast<Isa>(level_slot().load(std::memory_order_relaxed));
}

bool set_isa(Isa isa) {
  if (!isa_available(isa)) return false;
  level_slot().store(static_cast<int>(isa), std::memory_order_relaxed);
  return true;
}

bool bf16_native() {
  const Isa a = active_isa();
  return (a == Isa::avx512 && cpu_features().avx512_bf16) || (a == Isa::neon && cpu_features().bf16);
}

const char* isa_name(Isa isa) {
  switch (isa) {
    case Isa::scalar:
      return "scalar";
    case Isa::avx2:
      return "avx2";
    case Isa::avx512:
      return "avx512";
    case Isa::neon:
      return "neon";
  }
  return "?";
}

bool parse_isa(const char* text, Isa* out) {
  for (Isa i : kAllIsas) {
    if (std::strcmp(text, isa_name(i)) == 0) {
      *out = i;
      return true;
    }
  }
  return false;
}

}  // namespace sure::kernels
