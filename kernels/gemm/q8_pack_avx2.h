// The q8 A micro-panel packer of the x86 q8 kernels, for MR rows (gemm_kernels.h layout). A full block of a
// row is quantised in registers with quantize_q8_block's operations (max |x|, s = max / 127, x · (127 / max)
// rounded to nearest even by vcvtps2dq, clamped to ±127), so bit for bit the same; partial blocks and missing
// rows go through quantize_q8_block itself. (Finite inputs: the scalar conversion of a NaN is undefined.)
// AVX2 instructions only; included by the *_avx2, *_avx2vnni and *_avx512vnni files, each of which gets its
// own copy (internal linkage), compiled with its flags.
#pragma once

#include <immintrin.h>

#include <algorithm>
#include <cstdint>
#include <cstring>

#include "kernels/gemm/q8_block.h"

namespace sure::kernels::gemm_detail {
namespace {

// One full block of 32 floats to 32 int8 at q; returns the scale.
inline float q8_quantize_block_avx2(const float* xr, int8_t* q) {
  const __m256 absmask = _mm256_castsi256_ps(_mm256_set1_epi32(0x7fffffff));
  __m256 v[4], m = _mm256_setzero_ps();
  for (int i = 0; i < 4; ++i) {
    v[i] = _mm256_loadu_ps(xr + 8 * i);
    m = _mm256_max_ps(_mm256_and_ps(v[i], absmask), m);
  }
  m = _mm256_max_ps(m, _mm256_permute2f128_ps(m, m, 1));
  m = _mm256_max_ps(m, _mm256_shuffle_ps(m, m, 0x4e));
  m = _mm256_max_ps(m, _mm256_shuffle_ps(m, m, 0xb1));
  const float amax = _mm256_cvtss_f32(m);
  const __m256 inv = _mm256_set1_ps(amax > 0.f ? 127.f / amax : 0.f);
  __m256i w[4];
  for (int i = 0; i < 4; ++i) w[i] = _mm256_cvtps_epi32(_mm256_mul_ps(v[i], inv));
  // int32 -> int8 with saturation (the packs interleave the 128-bit lanes: vpermd restores the order)
  const __m256i b8 = _mm256_packs_epi16(_mm256_packs_epi32(w[0], w[1]), _mm256_packs_epi32(w[2], w[3]));
  const __m256i ordered = _mm256_permutevar8x32_epi32(b8, _mm256_setr_epi32(0, 4, 1, 5, 2, 6, 3, 7));
  _mm256_storeu_si256(reinterpret_cast<__m256i*>(q), _mm256_max_epi8(ordered, _mm256_set1_epi8(-127)));
  return amax / 127.f;
}

// kRowBytes: bytes per row and block, 36, or 40 for a variant with row sums (written after it by the driver).
template <int MR, int kRowBytes = kQ8Block + 4>
void q8_pack_a_avx2(const float* x, int64_t ldx, int rows, int kvalid, int kc, int8_t* out) {
  alignas(32) int8_t q[kQ8Block];
  for (int kb = 0; kb < kc; kb += kQ8Block, out += kRowBytes * MR) {
    float* scales = reinterpret_cast<float*>(out + kQ8Block * MR);
    for (int r = 0; r < MR; ++r) {
      const int n = r < rows ? std::clamp(kvalid - kb, 0, kQ8Block) : 0;
      const float* xr = x + r * ldx + kb;
      scales[r] = n < kQ8Block ? quantize_q8_block(xr, n, q) : q8_quantize_block_avx2(xr, q);
      for (int g = 0; g < kQ8Block / 4; ++g) std::memcpy(out + 4 * (g * MR + r), q + 4 * g, 4);
    }
  }
}

}  // namespace
}  // namespace sure::kernels::gemm_detail
