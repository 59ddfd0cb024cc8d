// q8_gemm_4x16__avx2vnni: the q8 GEMM on the VEX form of vpdpbusd (AVX-VNNI: CPUs with AVX2 and VNNI but no
// AVX-512), bit-identical to the scalar reference. The arithmetic is q8_gemm_8x32__avx512vnni's (weights made
// unsigned by b + 128 per panel load, activations broadcast signed, the int32 accumulators of each block
// started from the row's −128 · Σa that the packed A carries) on 4 rows × 2 ymm of 8 columns: 8 int32
// accumulators, the fp32 ones in an L1 array.
#include "kernels/gemm/gemm_kernels.h"
#include "kernels/gemm/q8_pack_avx2.h"
#include "kernels/math/x86_simd.h"

namespace sure::kernels::gemm_detail {
namespace {

constexpr int kMr = 4, kVecs = 2;              // 4 rows × 2 ymm of 8 int32 columns
constexpr int kABlock = (kQ8Block + 8) * kMr;  // bytes of one packed A block: values, scales, row sums

inline __m256i broadcast_i32(const int8_t* p) {
  return _mm256_broadcastd_epi32(_mm_loadu_si32(p));
}

}  // namespace

void q8_gemm_4x16__avx2vnni(int64_t kblocks, const int8_t* a, const int8_t* b, int64_t ldb, float* tile,
                            int64_t ldt, bool accumulate) {
  alignas(32) float acc[kMr][8 * kVecs] = {};
  const __m256i flip = _mm256_set1_epi8(-128);
  for (int64_t kb = 0; kb < kblocks; ++kb, a += kABlock, b += 36 * ldb) {
    const int8_t* sums = a + (kQ8Block + 4) * kMr;
    __m256i d[kMr][kVecs];
    for (int r = 0; r < kMr; ++r)
      for (int v = 0; v < kVecs; ++v) d[r][v] = broadcast_i32(sums + 4 * r);
#pragma GCC unroll 8
    for (int g = 0; g < kQ8Block / 4; ++g) {
      __m256i bu[kVecs];
      for (int v = 0; v < kVecs; ++v)
        bu[v] =
            _mm256_xor_si256(_mm256_loadu_si256(reinterpret_cast<const __m256i*>(b + 4 * g * ldb) + v), flip);
      for (int r = 0; r < kMr; ++r) {
        const __m256i ar = broadcast_i32(a + 4 * (g * kMr + r));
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
        const __m256 t = _mm256_mul_ps(_mm256_cvtepi32_ps(d[r][v]), _mm256_mul_ps(s, sbv[v]));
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

void q8_pack_a_4__avx2vnni(const float* x, int64_t ldx, int rows, int kvalid, int kc, int8_t* a) {
  q8_pack_a_avx2<kMr, kQ8Block + 8>(x, ldx, rows, kvalid, kc, a);
}

}  // namespace sure::kernels::gemm_detail
