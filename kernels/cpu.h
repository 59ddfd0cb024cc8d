// CPU feature detection and the process-wide kernel ISA level.
//
// The level is detected once (CPUID + XGETBV, so the OS must enable the AVX / AVX-512 register state) and can
// be forced lower with the environment variable SURE_ISA=scalar|avx2|avx512. Every kernel family dispatches
// on active_isa(); tests and benchmarks switch the level with set_isa() to cover every variant the host can
// run.
#pragma once

namespace sure::kernels {

enum class Isa { scalar = 0, avx2 = 1, avx512 = 2 };

struct CpuFeatures {
  bool avx2_fma = false;     // AVX2 + FMA3 + F16C, OS-enabled YMM state
  bool avx512 = false;       // AVX-512 F/BW/DQ/VL, OS-enabled ZMM state
  bool avx512_bf16 = false;  // AVX512-BF16 (vdpbf16ps, vcvtne2ps2bf16)
};

// What the processor and OS support (detected once, cached).
const CpuFeatures& cpu_features();

// Highest level both supported by the CPU and compiled into this binary.
Isa best_isa();

// True if `isa` is compiled in and runnable here.
bool isa_available(Isa isa);

// The level kernels use now: SURE_ISA (if set and valid) capped by best_isa(), else best_isa().
Isa active_isa();

// Force a level (tests, benchmarks). Returns false, changing nothing, if the level is not available.
bool set_isa(Isa isa);

// True when bf16 kernels can use AVX512-BF16 at the active level.
bool bf16_native();

const char* isa_name(Isa isa);

// Parse "scalar" | "avx2" | "avx512"; returns false on anything else.
bool parse_isa(const char* text, Isa* out);

}  // namespace sure::kernels
