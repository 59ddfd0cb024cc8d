// q8_gemm_8x32__avx512vnni: the q8 GEMM on vpdpbusd (AVX512-VNNI), bit-identical to the scalar reference.
//
// vpdpbusd multiplies unsigned bytes by signed bytes. The weights are made unsigned on the fly, b + 128 (one
// vpxord per panel load, shared by the tile's rows), and the activations, broadcast 4 bytes at a time, stay
// signed: dot(b + 128, a) = dot(b, a) + 128 · Σa. Each row's block sum Σa comes from the packed A block
// itself (vpdpbusd with ones: 4 instructions a block for 8 rows), and −128 · Σa is added to the int32
// accumulators after the block's last vpdpbusd (added first, the sum's latency would stall every chain),
// which leaves the exact dot. |128 · Σa| ≤ 2^19 and every partial sum stays far inside int32: the dot is
// exact, as in every q8 variant, and the per-block scaling (float(d) · (sa · sb), then the add, no FMA) is
// the reference's, so the results are the scalar ones bit for bit. The packed layouts are the common q8 ones
// (gemm_kernels.h): A 8 rows (36 bytes a row and block), B a 32-wide slice of a panel (2 zmm per 4-k group).
#include <cstring>

#include "kernels/gemm/gemm_kernels.h"
#include "kernels/gemm/q8_pack_avx2.h"
#include "kernels/math/x86_simd.h"

namespace sure::kernels::gemm_detail {
namespace {

constexpr int kMr = 8, kVecs = 2;  // 8 rows × 2 zmm of 16 int32 columns

// −128 · Σa of each row of one packed A block (32 values a row, 4-byte group g of row r at dword g·8 + r).
inline void neg128_row_sums(const int8_t* a, int32_t* out) {
  const __m512i ones = _mm512_set1_epi8(1);
  __m512i s = _mm512_setzero_si512();
  for (int i = 0; i < kMr * kQ8Block / 64; ++i)
    s = _mm512_dpbusd_epi32(s, ones, _mm512_loadu_si512(a + 64 * i));
  const __m256i rows = _mm256_add_epi32(_mm512_castsi512_si256(s), _mm512_extracti64x4_epi64(s, 1));
  _mm256_store_si256(reinterpret_cast<__m256i*>(out),
                     _mm256_sub_epi32(_mm256_setzero_si256(), _mm256_slli_epi32(rows, 7)));
}

}  // namespace

void q8_gemm_8x32__avx512vnni(int64_t kblocks, const int8_t* a, const int8_t* b, int64_t ldb, float* tile,
                              int64_t ldt, bool accumulate) {
  alignas(64) float acc[kMr][16 * kVecs] = {};
  alignas(32) int32_t corr[kMr];
  const __m512i flip = _mm512_set1_epi8(-128);
  for (int64_t kb = 0; kb < kblocks; ++kb, a += 36 * kMr, b += 36 * ldb) {
    neg128_row_sums(a, corr);
    __m512i d[kMr][kVecs];
    for (int r = 0; r < kMr; ++r)
      for (int v = 0; v < kVecs; ++v) d[r][v] = _mm512_setzero_si512();
#pragma GCC unroll 8
    for (int g = 0; g < kQ8Block / 4; ++g) {
      __m512i bu[kVecs];
      for (int v = 0; v < kVecs; ++v)
        bu[v] = _mm512_xor_si512(_mm512_loadu_si512(b + 4 * g * ldb + 64 * v), flip);
      for (int r = 0; r < kMr; ++r) {
        int32_t bits;
        std::memcpy(&bits, a + 4 * (g * kMr + r), 4);
        const __m512i ar = _mm512_set1_epi32(bits);
        for (int v = 0; v < kVecs; ++v) d[r][v] = _mm512_dpbusd_epi32(d[r][v], bu[v], ar);
      }
    }
    const float* sa = reinterpret_cast<const float*>(a + kQ8Block * kMr);
    const float* sb = reinterpret_cast<const float*>(b + kQ8Block * ldb);
    __m512 sbv[kVecs];
    for (int v = 0; v < kVecs; ++v) sbv[v] = _mm512_loadu_ps(sb + 16 * v);
    for (int r = 0; r < kMr; ++r) {
      const __m512 s = _mm512_set1_ps(sa[r]);
      for (int v = 0; v < kVecs; ++v) {
        const __m512i dot = _mm512_add_epi32(d[r][v], _mm512_set1_epi32(corr[r]));
        const __m512 t = _mm512_mul_ps(_mm512_cvtepi32_ps(dot), _mm512_mul_ps(s, sbv[v]));
        _mm512_store_ps(acc[r] + 16 * v, _mm512_add_ps(_mm512_load_ps(acc[r] + 16 * v), t));
      }
    }
  }
  for (int r = 0; r < kMr; ++r)
    for (int v = 0; v < kVecs; ++v) {
      float* t = tile + r * ldt + 16 * v;
      const __m512 x = _mm512_load_ps(acc[r] + 16 * v);
      _mm512_storeu_ps(t, accumulate ? _mm512_add_ps(_mm512_loadu_ps(t), x) : x);
    }
}

void q8_pack_a_8__avx512vnni(const float* x, int64_t ldx, int rows, int kvalid, int kc, int8_t* a) {
  q8_pack_a_avx2<kMr>(x, ldx, rows, kvalid, kc, a);
}

}  // namespace sure::kernels::gemm_detail
