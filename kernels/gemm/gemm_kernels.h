// GEMM micro-kernel contract (internal to kernels/gemm; the public API is gemm.h).
//
// A micro-kernel computes one MR×32 tile over one K block (KC values) with every accumulator in registers:
//
//   tile[r][j] (+)= Σ_{k<KC} a[k][r] · b[k][j]      r < MR, j < 32
//
//   a: packed A micro-panel of this K block, k-major: a[k*MR + r] (rows past the matrix edge are zero)
//   b: the K block's part of one packed weight panel (gemm.h layout): b[k*32 + j]
//   tile: MR×32 floats, row stride ldt (64-byte aligned rows): written when !accumulate (never read),
//         added to when accumulate (later K blocks)
//
// bf16 kernels take K/2 pairs: a is uint32 pairs a[q*MR + r] = bf16(A[r][2q]) | bf16(A[r][2q+1]) << 16 and b
// the interleaved bf16 panel (gemm.h). The caller applies the epilogue to the tile and stores only the valid
// part, so edge tiles need no special code here. Kernels are single-threaded and pure.
#pragma once

#include <cstdint>

namespace sure::kernels::gemm_detail {

using F32Kernel = void (*)(int64_t k, const float* a, const float* b, float* tile, int64_t ldt,
                           bool accumulate);
using Bf16Kernel = void (*)(int64_t kpairs, const uint32_t* a, const uint16_t* b, float* tile, int64_t ldt,
                            bool accumulate);

// Packs one A micro-panel: rows (<= MR) rows of X, k columns, into a[p*MR + r], rows past `rows` zero. The
// bf16 form packs kpairs pairs of which the first kvalid columns are real (the rest zero).
using F32PackA = void (*)(const float* x, int64_t ldx, int rows, int64_t k, float* a);
using Bf16PackA = void (*)(const float* x, int64_t ldx, int rows, int kvalid, int64_t kpairs, uint32_t* a);

struct MicroKernels {
  int mr;
  F32Kernel f32;
  Bf16Kernel bf16;
  F32PackA pack_f32;  // null: the generic packers
  Bf16PackA pack_bf16;
  F32Kernel f32_row;  // one-row f32 kernel for m == 1 (a = the row itself), or null
};

void f32_gemm_4x32__scalar(int64_t k, const float* a, const float* b, float* tile, int64_t ldt,
                           bool accumulate);
void bf16_gemm_4x32__scalar(int64_t kpairs, const uint32_t* a, const uint16_t* b, float* tile, int64_t ldt,
                            bool accumulate);

#if defined(SURE_KERNELS_AVX2)
void f32_gemm_6x32__avx2(int64_t k, const float* a, const float* b, float* tile, int64_t ldt,
                         bool accumulate);
void bf16_gemm_6x32__avx2(int64_t kpairs, const uint32_t* a, const uint16_t* b, float* tile, int64_t ldt,
                          bool accumulate);
#endif
#if defined(SURE_KERNELS_AVX512)
void f32_gemm_14x32__avx512(int64_t k, const float* a, const float* b, float* tile, int64_t ldt,
                            bool accumulate);
void f32_gemm_1x32__avx512(int64_t k, const float* a, const float* b, float* tile, int64_t ldt,
                           bool accumulate);
void f32_pack_a_14__avx512(const float* x, int64_t ldx, int rows, int64_t k, float* a);
void bf16_gemm_14x32__avx512bf16(int64_t kpairs, const uint32_t* a, const uint16_t* b, float* tile,
                                 int64_t ldt, bool accumulate);
void bf16_pack_a_14__avx512bf16(const float* x, int64_t ldx, int rows, int kvalid, int64_t kpairs,
                                uint32_t* a);
#endif

}  // namespace sure::kernels::gemm_detail
