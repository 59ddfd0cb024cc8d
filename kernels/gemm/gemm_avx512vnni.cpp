// q8_gemm_8x32__avx512vnni: the q8 GEMM on vpdpbusd (AVX512-VNNI), bit-identical to the scalar reference.
//
// vpdpbusd multiplies unsigned bytes by signed bytes. The weights are made unsigned on the fly, b + 128 (one
// vpxord per panel load, shared by the tile's 8 rows), and the activations, broadcast 4 bytes at a time from
// memory, stay signed: dot(b + 128, a) = dot(b, a) + 128 · Σa. The packed A carries −128 · Σa of each row and
// block (q8_row_sums, gemm_kernels.h), and each block's int32 accumulators start from it, so after the
// block's last vpdpbusd they hold the exact dot. |128 · Σa| ≤ 2^19 and every partial sum stays far inside
// int32: the dot is exact, as in every q8 variant, and the per-block scaling (float(d) · (sa · sb), then the
// add, no FMA) is the reference's, so the results are the scalar ones bit for bit. On Zen 5 vpdpbusd and the
// fp32 multiplies share two pipes, while the flip, the conversion and the add run beside them: a block is 8
// vpdpbusd and 2 multiplies per accumulator on those pipes. B is a 32-wide slice of a panel (2 zmm per 4-k
// group); 8 rows × 2 zmm are 16 accumulators.
#include <cstring>

#include "kernels/gemm/gemm_kernels.h"
#include "kernels/gemm/q8_pack_avx2.h"
#include "kernels/math/x86_simd.h"

namespace sure::kernels::gemm_detail {
namespace {

constexpr int kMr = 8, kVecs = 2;              // 8 rows × 2 zmm of 16 int32 columns
constexpr int kABlock = (kQ8Block + 8) * kMr;  // bytes of one packed A block: values, scales, row sums

inline __m512i broadcast_i32(const int8_t* p) {
  return _mm512_broadcastd_epi32(_mm_loadu_si32(p));
}

// acc[r] += float(d[r]) · (sa[r] · sb), the reference's order and roundings.
inline void scale_block(__m512i (&d)[kMr][kVecs], const int8_t* a, const int8_t* b, int64_t ldb,
                        float (&acc)[kMr][16 * kVecs]) {
  const float* sa = reinterpret_cast<const float*>(a + kQ8Block * kMr);
  const float* sb = reinterpret_cast<const float*>(b + kQ8Block * ldb);
  __m512 sbv[kVecs];
  for (int v = 0; v < kVecs; ++v) sbv[v] = _mm512_loadu_ps(sb + 16 * v);
  for (int r = 0; r < kMr; ++r) {
    const __m512 s = _mm512_set1_ps(sa[r]);
    for (int v = 0; v < kVecs; ++v) {
      const __m512 t = _mm512_mul_ps(_mm512_cvtepi32_ps(d[r][v]), _mm512_mul_ps(s, sbv[v]));
      _mm512_store_ps(acc[r] + 16 * v, _mm512_add_ps(_mm512_load_ps(acc[r] + 16 * v), t));
    }
  }
}

}  // namespace

void q8_gemm_8x32__avx512vnni(int64_t kblocks, const int8_t* a, const int8_t* b, int64_t ldb, float* tile,
                              int64_t ldt, bool accumulate) {
  alignas(64) float acc[kMr][16 * kVecs] = {};
  const __m512i flip = _mm512_set1_epi8(-128);
  for (int64_t kb = 0; kb < kblocks; ++kb, a += kABlock, b += 36 * ldb) {
    const int8_t* sums = a + (kQ8Block + 4) * kMr;
    __m512i d[kMr][kVecs];
    for (int r = 0; r < kMr; ++r)
      for (int v = 0; v < kVecs; ++v) d[r][v] = broadcast_i32(sums + 4 * r);
#pragma GCC unroll 8
    for (int g = 0; g < kQ8Block / 4; ++g) {
      __m512i bu[kVecs];
      for (int v = 0; v < kVecs; ++v)
        bu[v] = _mm512_xor_si512(_mm512_loadu_si512(b + 4 * g * ldb + 64 * v), flip);
      for (int r = 0; r < kMr; ++r) {
        const __m512i ar = broadcast_i32(a + 4 * (g * kMr + r));
        for (int v = 0; v < kVecs; ++v) d[r][v] = _mm512_dpbusd_epi32(d[r][v], bu[v], ar);
      }
    }
    scale_block(d, a, b, ldb, acc);
  }
  for (int r = 0; r < kMr; ++r)
    for (int v = 0; v < kVecs; ++v) {
      float* t = tile + r * ldt + 16 * v;
      const __m512 x = _mm512_load_ps(acc[r] + 16 * v);
      _mm512_storeu_ps(t, accumulate ? _mm512_add_ps(_mm512_loadu_ps(t), x) : x);
    }
}

void q8_pack_a_8__avx512vnni(const float* x, int64_t ldx, int rows, int kvalid, int kc, int8_t* a) {
  q8_pack_a_avx2<kMr, kQ8Block + 8>(x, ldx, rows, kvalid, kc, a);
}

}  // namespace sure::kernels::gemm_detail
