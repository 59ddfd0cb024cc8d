#include "kernels/cpu.h"

#include <cpuid.h>

#include <atomic>
#include <cstdio>
#include <cstdlib>
#include <cstring>

namespace sure::kernels {
namespace {

unsigned long long xgetbv0() {
  unsigned eax = 0, edx = 0;
  __asm__ volatile("xgetbv" : "=a"(eax), "=d"(edx) : "c"(0));
  return (static_cast<unsigned long long>(edx) << 32) | eax;
}

CpuFeatures detect() {
  CpuFeatures f;
  unsigned a = 0, b = 0, c = 0, d = 0;
  if (!__get_cpuid(1, &a, &b, &c, &d)) return f;
  const bool osxsave = c & (1u << 27), fma = c & (1u << 12), f16c = c & (1u << 29);
  if (!osxsave) return f;
  const unsigned long long xcr0 = xgetbv0();
  const bool ymm_os = (xcr0 & 0x6) == 0x6;
  const bool zmm_os = (xcr0 & 0xe6) == 0xe6;
  if (__get_cpuid_max(0, nullptr) < 7) return f;
  __cpuid_count(7, 0, a, b, c, d);
  const bool avx2 = b & (1u << 5);
  const bool f512 = b & (1u << 16), dq = b & (1u << 17), bw = b & (1u << 30), vl = b & (1u << 31);
  f.avx2_fma = ymm_os && avx2 && fma && f16c;
  f.avx512 = f.avx2_fma && zmm_os && f512 && dq && bw && vl;
  __cpuid_count(7, 1, a, b, c, d);
  f.avx512_bf16 = f.avx512 && (a & (1u << 5));
  return f;
}

Isa compiled_cap() {
#if defined(SURE_KERNELS_AVX512)
  return Isa::avx512;
#elif defined(SURE_KERNELS_AVX2)
  return Isa::avx2;
#else
  return Isa::scalar;
#endif
}

Isa initial_isa() {
  Isa level = best_isa();
  if (const char* env = std::getenv("SURE_ISA"); env && *env) {
    Isa wanted;
    if (!parse_isa(env, &wanted)) {
      std::fprintf(stderr, "sure: ignoring SURE_ISA=%s (expected scalar, avx2 or avx512)\n", env);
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

const CpuFeatures& cpu_features() {
  static const CpuFeatures f = detect();
  return f;
}

Isa best_isa() {
  const CpuFeatures& f = cpu_features();
  Isa hw = f.avx512 ? Isa::avx512 : f.avx2_fma ? Isa::avx2 : Isa::scalar;
  return static_cast<int>(hw) < static_cast<int>(compiled_cap()) ? hw : compiled_cap();
}

bool isa_available(Isa isa) {
  if (isa == Isa::avx2) {
#if !defined(SURE_KERNELS_AVX2)
    return false;
#endif
  }
  return static_cast<int>(isa) <= static_cast<int>(best_isa());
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
  return active_isa() == Isa::avx512 && cpu_features().avx512_bf16;
}

const char* isa_name(Isa isa) {
  switch (isa) {
    case Isa::scalar:
      return "scalar";
    case Isa::avx2:
      return "avx2";
    case Isa::avx512:
      return "avx512";
  }
  return "?";
}

bool parse_isa(const char* text, Isa* out) {
  for (Isa i : {Isa::scalar, Isa::avx2, Isa::avx512}) {
    if (std::strcmp(text, isa_name(i)) == 0) {
      *out = i;
      return true;
    }
  }
  return false;
}

}  // namespace sure::kernels
