// CPU feature detection and the process-wide kernel ISA level.
//
// The level is detected once and can be forced lower with the environment variable
// SURE_ISA=scalar|avx2|avx512 (x86-64) or SURE_ISA=scalar|neon (aarch64). x86-64: CPUID + XGETBV, so the OS
// must enable the AVX / AVX-512 register state (cpu_x86.cpp); aarch64: getauxval(AT_HWCAP / AT_HWCAP2), the
// kernel's view of the ID registers (cpu_aarch64.cpp). Every kernel family dispatches on active_isa(); tests
// and benchmarks switch the level with set_isa() to cover every variant the host can run.
//
// The levels of one architecture are ordered (scalar < avx2 < avx512, scalar < neon); a build holds the
// levels of its target architecture only, so levels of the two architectures are never compared.
#pragma once

namespace sure::kernels {

enum class Isa { scalar = 0, avx2 = 1, avx512 = 2, neon = 3 };

struct CpuFeatures {
  // x86-64
  bool avx2_fma = false;     // AVX2 + FMA3 + F16C, OS-enabled YMM state
  bool avx512 = false;       // AVX-512 F/BW/DQ/VL, OS-enabled ZMM state
  bool avx512_bf16 = false;  // AVX512-BF16 (vdpbf16ps, vcvtne2ps2bf16)
  bool avx512_vnni = false;  // AVX512-VNNI (vpdpbusd on zmm)
  bool avx_vnni = false;     // AVX-VNNI (the VEX vpdpbusd on ymm; CPUs with or without AVX-512)
  // aarch64 (HWCAP names)
  bool neon = false;     // asimd: Advanced SIMD, fp32 FMLA (every ARMv8-A core)
  bool dotprod = false;  // asimddp: SDOT / UDOT (ARMv8.2+, optional; Cortex-A55/A76, Neoverse N1)
  bool bf16 = false;     // bf16: BFMMLA / BFDOT / BFCVT (FEAT_BF16; Neoverse V1/N2, Cortex-X2+)
  bool i8mm = false;     // i8mm: SMMLA / USMMLA (FEAT_I8MM)
};

// The features the kernels may use (detected once, cached): the host's, except in an emulated build
// (x86_emulated()), where AVX-512 F/BW/DQ/VL, AVX512-BF16 and VNNI are present whenever the host has AVX2 +
// FMA, since their kernels then run on AVX2 instructions.
const CpuFeatures& cpu_features();

// What the processor and OS support.
const CpuFeatures& host_cpu_features();

// True in a build with SURE_AVX512_EMU (the CI lane .ci/test-avx512-emu): the AVX-512, AVX512-BF16 and
// VNNI kernels are compiled against SIMDe (kernels/math/x86_simd.h), never to those instructions.
bool x86_emulated();

// Highest level both supported by the CPU and compiled into this binary.
Isa best_isa();

// True if `isa` is compiled in and runnable here.
bool isa_available(Isa isa);

// The level kernels use now: SURE_ISA (if set and valid) capped by best_isa(), else best_isa().
Isa active_isa();

// Force a level (tests, benchmarks). Returns false, changing nothing, if the level is not available.
bool set_isa(Isa isa);

// True when bf16 kernels can use native bf16 dot products at the active level (AVX512-BF16 or FEAT_BF16).
bool bf16_native();

const char* isa_name(Isa isa);

// Parse "scalar" | "avx2" | "avx512" | "neon"; returns false on anything else.
bool parse_isa(const char* text, Isa* out);

namespace detail {
// The target architecture's detection (cpu_x86.cpp or cpu_aarch64.cpp, one of them is built).
CpuFeatures detect_cpu_features();
}  // namespace detail

}  // namespace sure::kernels
