// The 14 × 32 fp32 accumulator tile shared by the AVX-512 fp32 and AVX512-BF16 micro-kernels (c<r>0, c<r>1
// hold row r's two zmm columns), and the 16 × 16 transpose of their A packers. Included only by *_avx512*.cpp
// files (compiled with AVX-512 enabled).
#pragma once

#include "kernels/math/x86_simd.h"

#define SURE_TILE_ROWS_14(X) X(0) X(1) X(2) X(3) X(4) X(5) X(6) X(7) X(8) X(9) X(10) X(11) X(12) X(13)

// Declares the zeroed accumulators.
#define SURE_TILE_ZERO_ROW(r) __m512 c##r##0 = _mm512_setzero_ps(), c##r##1 = _mm512_setzero_ps();
#define SURE_TILE_ZERO_14X32() SURE_TILE_ROWS_14(SURE_TILE_ZERO_ROW)

// Stores (accumulate: adds to) the tile at `tile` with row stride `ldt`.
#define SURE_TILE_STORE_ROW(r)                                             \
  if (accumulate) {                                                        \
    c##r##0 = _mm512_add_ps(c##r##0, _mm512_load_ps(tile + r * ldt));      \
    c##r##1 = _mm512_add_ps(c##r##1, _mm512_load_ps(tile + r * ldt + 16)); \
  }                                                                        \
  _mm512_store_ps(tile + r * ldt, c##r##0);                                \
  _mm512_store_ps(tile + r * ldt + 16, c##r##1);
#define SURE_TILE_STORE_14X32() SURE_TILE_ROWS_14(SURE_TILE_STORE_ROW)

namespace sure::kernels::gemm_detail {

// In-register transpose of 16 rows × 16 floats: on return r[c] holds column c (lane i = row i).
inline void transpose16(__m512 r[16]) {
  __m512 t[16], u[16];
  for (int i = 0; i < 8; ++i) {  // 32-bit interleave of row pairs
    t[2 * i] = _mm512_unpacklo_ps(r[2 * i], r[2 * i + 1]);
    t[2 * i + 1] = _mm512_unpackhi_ps(r[2 * i], r[2 * i + 1]);
  }
  for (int g = 0; g < 4; ++g) {  // 64-bit interleave: u[4g + j] = rows 4g..4g+3 of columns j, j+4, j+8, j+12
    const __m512d a = _mm512_castps_pd(t[4 * g]), b = _mm512_castps_pd(t[4 * g + 1]);
    const __m512d c = _mm512_castps_pd(t[4 * g + 2]), d = _mm512_castps_pd(t[4 * g + 3]);
    u[4 * g + 0] = _mm512_castpd_ps(_mm512_unpacklo_pd(a, c));
    u[4 * g + 1] = _mm512_castpd_ps(_mm512_unpackhi_pd(a, c));
    u[4 * g + 2] = _mm512_castpd_ps(_mm512_unpacklo_pd(b, d));
    u[4 * g + 3] = _mm512_castpd_ps(_mm512_unpackhi_pd(b, d));
  }
  for (int j = 0; j < 4; ++j) {  // 128-bit lanes: gather the four row groups of columns j, j+4, j+8, j+12
    const __m512 x0 = _mm512_shuffle_f32x4(u[j], u[4 + j], 0x44),
                 x1 = _mm512_shuffle_f32x4(u[j], u[4 + j], 0xEE);
    const __m512 y0 = _mm512_shuffle_f32x4(u[8 + j], u[12 + j], 0x44);
    const __m512 y1 = _mm512_shuffle_f32x4(u[8 + j], u[12 + j], 0xEE);
    r[j] = _mm512_shuffle_f32x4(x0, y0, 0x88);
    r[j + 4] = _mm512_shuffle_f32x4(x0, y0, 0xDD);
    r[j + 8] = _mm512_shuffle_f32x4(x1, y1, 0x88);
    r[j + 12] = _mm512_shuffle_f32x4(x1, y1, 0xDD);
  }
}

}  // namespace sure::kernels::gemm_detail
