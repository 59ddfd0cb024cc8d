// The 14 × 32 fp32 accumulator tile shared by the AVX-512 fp32 and AVX512-BF16 micro-kernels: c<r>0, c<r>1
// hold row r's two zmm columns. Included only by *_avx512*.cpp files (compiled with AVX-512 enabled).
#pragma once

#include <immintrin.h>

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
