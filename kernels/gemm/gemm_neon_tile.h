// The 8 × 12 fp32 accumulator tile of the NEON GEMM micro-kernels (gemm_neon.cpp, gemm_neonbf16.cpp): 24
// q-registers c<row><0..2>, zeroed at the start and stored (optionally added to the tile) at the end. Each
// kernel defines its own per-k update and #undefs these after its function.
#pragma once

#include <arm_neon.h>

#define SURE_ROWS_8(X) X(0) X(1) X(2) X(3) X(4) X(5) X(6) X(7)
#define SURE_ZERO(r) float32x4_t c##r##0 = vdupq_n_f32(0.f), c##r##1 = c##r##0, c##r##2 = c##r##0;
#define SURE_STORE(r)                                 \
  {                                                   \
    float* t = tile + (r)*ldt;                        \
    if (accumulate) {                                 \
      c##r##0 = vaddq_f32(c##r##0, vld1q_f32(t));     \
      c##r##1 = vaddq_f32(c##r##1, vld1q_f32(t + 4)); \
      c##r##2 = vaddq_f32(c##r##2, vld1q_f32(t + 8)); \
    }                                                 \
    vst1q_f32(t, c##r##0);                            \
    vst1q_f32(t + 4, c##r##1);                        \
    vst1q_f32(t + 8, c##r##2);                        \
  }
