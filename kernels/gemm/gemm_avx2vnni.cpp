// q8_gemm_4x16__avx2vnni: the q8 GEMM on the VEX form of vpdpbusd (AVX-VNNI: CPUs with AVX2 and VNNI but no
// AVX-512), bit-identical to the scalar reference. The arithmetic is q8_gemm_8x32__avx512vnni's (weights made
// unsigned by b + 128 per panel load, activations broadcast signed, −128 · Σa of the row's block added to the
// int32 accumulators at the block's end) on 4 rows × 2 ymm of 8 columns: 8 int32 accumulators, the fp32 ones
// in an L1 array, as in q8_gemm_4x16__avx2 (whose A packer it shares).
#include <cstring>

#include "kernels/gemm/gemm_kernels.h"
#include "kernels/math/x86_simd.h"

namespace sure::kernels::gemm_detail {
namespace {

constexpr int kMr = 4, kVecs = 2;  // 4 rows × 2 ymm of 8 int32 columns

// −128 · Σa of each row of one packed A block (4-byte group g of row r at dword g·4 + r).
inline void neg128_row_sums(const int8_t* a, int32_t* out) {
  const __m256i ones = _mm256_set1_epi8(1);
  __m256i s = _mm256_setzero_si256();
  for (int i = 0; i < kMr * kQ8Block / 32; ++i)
    s = _mm256_dpbusd_avx_epi32(s, ones, _mm256_loadu_si256(reinterpret_cast<const __m256i*>(a) + i));
  const __m128i rows = _mm_add_epi32(_mm256_castsi256_si128(s), _mm256_extracti128_si256(s, 1));
  _mm_store_si128(reinterpret_cast<__m128i*>(out),
                  _mm_sub_epi32(_mm_setzero_si128(), _mm_slli_epi32(rows, 7)));
}

}  // namespace

void q8_gemm_4x16__avx2vnni(int64_t kblocks, const int8_t* a, const int8_t* b, int64_t ldb, float* tile,
                            int64_t ldt, bool accumulate) {
  alignas(32) float acc[kMr][8 * kVecs] = {};
  alignas(16) int32_t corr[kMr];
  const __m256i flip = _mm256_set1_epi8(-128);
  for (int64_t kb = 0; kb < kblocks; ++kb, a += 36 * kMr, b += 36 * ldb) {
    neg128_row_sums(a, corr);
    __m256i d[kMr][kVecs];
    for (int r = 0; r < kMr; ++r)
      for (int v = 0; v < kVecs; ++v) d[r][v] = _mm256_setzero_si256();
#pragma GCC unroll 8
    for (int g = 0; g < kQ8Block / 4; ++g) {
      __m256i bu[kVecs];
      for (int v = 0; v < kVecs; ++v)
        bu[v] =
            _mm256_xor_si256(_mm256_loadu_si256(reinterpret_cast<const __m256i*>(b + 4 * g * ldb) + v), flip);
      for (int r = 0; r < kMr; ++r) {
        int32_t bits;
        std::memcpy(&bits, a + 4 * (g * kMr + r), 4);
        const __m256i ar = _mm256_set1_epi32(bits);
        for (int v = 0; v < kVecs; ++v) d[r][v] = _mm256_dpbusd_avx_epi32(d[r][v], bu[v], ar);
      }
    }
    const float* sa = reinterpret_cast<const float*>(a + kQ8Block * kMr);
    const float* sb = reinterpret_cast<const float*>(b + kQ8Block * ldb);
    __m256 sbv[kVecs];
    for (int v = 0; v < kVecs; ++v) sbv[v] = _mm256_loadu_ps(sb + 8 * v);
    for (int r = 0; r < kMr; ++r) {
      const __m256 s = _mm256_set1_ps(sa[r]);
      for (int v = 0; v < kVecs; ++v) {
        const __m256i dot = _mm256_add_epi32(d[r][v], _mm256_set1_epi32(corr[r]));
        const __m256 t = _mm256_mul_ps(_mm256_cvtepi32_ps(dot), _mm256_mul_ps(s, sbv[v]));
        _mm256_store_ps(acc[r] + 8 * v, _mm256_add_ps(_mm256_load_ps(acc[r] + 8 * v), t));
      }
    }
  }
  for (int r = 0; r < kMr; ++r)
    for (int v = 0; v < kVecs; ++v) {
      float* t = tile + r * ldt + 8 * v;
      const __m256 x = _mm256_load_ps(acc[r] + 8 * v);
      _mm256_storeu_ps(t, accumulate ? _mm256_add_ps(_mm256_loadu_ps(t), x) : x);
    }
}

}  // namespace sure::kernels::gemm_detail
