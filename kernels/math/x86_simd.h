// The x86 intrinsics of the kernel files, native or emulated. Every x86 kernel file (and the headers they
// share: simd.h, vmath.h, the GEMM tile) includes this header instead of <immintrin.h>.
//
// Native (the default): <immintrin.h>; the ISA sections are selected by the compiler's -m flags.
// Emulated (SURE_X86_EMU, set per file by kernels/CMakeLists.txt under SURE_AVX512_EMU=ON for the
// *_avx512*.cpp and *_avx2vnni.cpp files): the file is compiled with the AVX2 flags only, and SIMDe
// (Debian libsimde-dev) implements the AVX-512 intrinsics with AVX2 instructions, under the intrinsics'
// own names (SIMDE_ENABLE_NATIVE_ALIASES). The intrinsics SIMDe 0.7 lacks are shims of our own
// (kernels/math/x86_emu.h, tested against the real instructions in tests/kernels/test_x86_emu.cpp). The
// emulated kernels run their own logic (tiles, masks, packing, indexing) on a CPU without AVX-512; the
// compiler's AVX-512 code generation is not tested that way.
//
// Either way a file tests the SURE_X86_* macros below, never __AVX512F__ and the like, for its ISA
// sections:
//   SURE_X86_AVX512     AVX-512 F/BW/DQ/VL (+ FMA): the *_avx512*.cpp files
//   SURE_X86_AVX512BF16 + AVX512-BF16: *_avx512bf16.cpp
//   SURE_X86_AVX512VNNI + AVX512-VNNI: *_avx512vnni.cpp
//   SURE_X86_AVXVNNI    AVX-VNNI (VEX vpdpbusd on ymm): *_avx2vnni.cpp
//   SURE_X86_EMULATED   the emulated form of the above
// SURE_X86_ZMM_PIN(x): an asm operand that keeps the vector x live and opaque to the optimiser (a "+v"
// register operand natively, a "+m" memory operand under emulation, where x is not a register).
#pragma once

#if defined(SURE_X86_EMU)

#define SIMDE_ENABLE_NATIVE_ALIASES
#include <simde/x86/avx2.h>
#include <simde/x86/avx512.h>
#include <simde/x86/fma.h>

#include "kernels/math/x86_emu.h"

#define SURE_X86_EMULATED 1
#define SURE_X86_AVX512 1
#if defined(SURE_X86_EMU_AVX512BF16)
#define SURE_X86_AVX512BF16 1
#endif
#if defined(SURE_X86_EMU_AVX512VNNI)
#define SURE_X86_AVX512VNNI 1
#endif
#if defined(SURE_X86_EMU_AVX2VNNI)
#undef SURE_X86_AVX512  // AVX2 + AVX-VNNI only
#define SURE_X86_AVXVNNI 1
#endif
#define SURE_X86_ZMM_PIN(x) "+m"(x)

#else  // native

#include <immintrin.h>

#if defined(__AVX512F__) && defined(__AVX512BW__) && defined(__AVX512DQ__) && defined(__AVX512VL__)
#define SURE_X86_AVX512 1
#endif
#if defined(SURE_X86_AVX512) && defined(__AVX512BF16__)
#define SURE_X86_AVX512BF16 1
#endif
#if defined(SURE_X86_AVX512) && defined(__AVX512VNNI__)
#define SURE_X86_AVX512VNNI 1
#endif
#if defined(__AVXVNNI__)
#define SURE_X86_AVXVNNI 1
#endif
#define SURE_X86_ZMM_PIN(x) "+v"(x)

#endif  // SURE_X86_EMU
