// AVX2 flash attention on q8 K/V with integer dot products (the variant of every q8 call at a fast head_dim
// on AVX2 CPUs without AVX-VNNI, which take attention_i8dot_avx2vnni.cpp; AVX-512 CPUs without VNNI keep
// the fp32 products of attention_avx512.cpp). The shared flash_task
// (attention_impl.h) runs the blocks, the masking and the fp32 online softmax; this file gives it its layouts
// and products (the kPairDot hooks), both on
//
//   vpmaddwd acc, a, b:  acc.i32[l] = a.i16[2l]·b.i16[2l] + a.i16[2l+1]·b.i16[2l+1]   (exact)
//
// QKᵀ: each query row is rounded to int16 once per task, q16 = round(q / sq) with sq = max|q| / 32767, and
//      the block's int8 key rows are widened to int16 at gather time:
//        St[j][i] = float(Σ_d q16[i][d]·k8[j][d]) · (sq_i·scale·log2e) · sk_j
//      (the int32 sum is exact: |q16·k8| <= 32767·127 and D <= 256 keep it below 2^31). Tile 3 keys × 16
//      queries = 6 accumulators; per dim pair: 2 Q loads, 3 key-pair broadcasts, 6 vpmaddwd.
// PV:  the value scale goes into the probabilities, p'[j][r] = p[j][r]·sv_j (p <= 1), rounded to int16 per
//      query row and block, p16 = round(p' / sp_r) with sp_r = max_j p'[j][r] / 32767; the block's int8 value
//      rows are widened to int16, pair-interleaved:
//        O[r][:] = alpha_r·O[r][:] + float(Σ_j p16[j][r]·v8[j][:]) · sp_r
//      (exact int32: BK·32767·127 < 2^31 for BK <= 96). Tile 4 rows × 16 dims = 8 accumulators; per key
//      pair: 2 V loads, 4 probability-pair broadcasts, 8 vpmaddwd.
// The tiles are smaller than the fp32 ones (6 × 16): vpmaddwd needs a register for its product besides the
// broadcast, and with 12 accumulators GCC 12 spilled them in both loops.
// Error against fp32 products on the same q8 K/V: each q moves by at most max|q|/65534, so a score moves by
// at most δ = scale·D·max|q|·max|k|/65534 and an output by at most (e^{2δ} − 1)·max|V|; each p' moves by at
// most half its row's step, sp_r/2 <= Σ_{j in block} p'_j/65534, so an output moves by at most
// BK·max|V|/65534 (the int8 weights are |v8| <= 127 times sv_j; the sum is normalised by l >= Σ p_j).
//
// Layouts (the flash_task buffers, read as 16-bit pairs):
//   Q (per group)  uint32 at p·16 + i: q16[i][2p] | q16[i][2p+1] << 16; then sq_i (fp32) at D/2·16 + i
//   K (per block)  int16 at j·D + d; sk_j (fp32) at float offset BK·D/2
//   V (per block)  int16 at ((j/2)·D + d)·2 + j%2; sv_j (fp32) at float offset BK·D/2
//   P (per group)  uint32 at q·16 + r: p16[2q][r] | p16[2q+1][r] << 16; sp_r on the stack
#include <immintrin.h>

#include "kernels/attention/attention_impl.h"

namespace sure::kernels::detail {
namespace {

using vmath::F32x8;
using vmath::kI16Max;

constexpr int kG = 16;           // the AVX2 query group (FlashShape<F32x8, D>)
constexpr int kQK = 3, kPV = 4;  // keys per QK tile, query rows per PV tile

inline __m256i madd_add(__m256i acc, __m256i a, __m256i b) {
  return _mm256_add_epi32(acc, _mm256_madd_epi16(a, b));
}

// st[k·16 + i] = float(Σ_p dot2(q[p·16 + i], kb[k·D + 2p ..])) · sq[i]·sk[k] for the 3 keys at kb.
template <int D>
void qk_tile_i16(const uint32_t* q, const int16_t* kb, const float* sk, const __m256 sq[2], float* st) {
  __m256i acc[kQK][2];
#pragma GCC unroll 3
  for (int k = 0; k < kQK; ++k) acc[k][0] = acc[k][1] = _mm256_setzero_si256();
#pragma GCC unroll 2
  for (int p = 0; p < D / 2; ++p) {
    const __m256i q0 = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(q + p * kG));
    const __m256i q1 = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(q + p * kG + 8));
#pragma GCC unroll 3
    for (int k = 0; k < kQK; ++k) {
      int32_t pair;
      std::memcpy(&pair, kb + k * D + 2 * p, 4);
      const __m256i kv = _mm256_set1_epi32(pair);
      acc[k][0] = madd_add(acc[k][0], q0, kv);
      acc[k][1] = madd_add(acc[k][1], q1, kv);
    }
  }
#pragma GCC unroll 3
  for (int k = 0; k < kQK; ++k) {
    const __m256 s = _mm256_set1_ps(sk[k]);
#pragma GCC unroll 2
    for (int v = 0; v < 2; ++v)
      _mm256_storeu_ps(st + k * kG + v * 8,
                       _mm256_mul_ps(_mm256_cvtepi32_ps(acc[k][v]), _mm256_mul_ps(sq[v], s)));
  }
}

// p'[j][r] = st[j·16 + r]·sv[j] rounded per row r to int16 pairs pp[q·16 + r] (keys 2q, 2q+1) with the
// row's scale sp[r] = max_j p'[j][r] / 32767 (0 for a row that sees no key of the block).
void pack_probs_i16(const float* st, int npad, const float* sv, uint32_t* pp, float* sp) {
  for (int v = 0; v < 2; ++v) {
    const float* s = st + v * 8;
    __m256 mx = _mm256_setzero_ps();
    for (int j = 0; j < npad; ++j)
      mx = _mm256_max_ps(mx, _mm256_mul_ps(_mm256_loadu_ps(s + j * kG), _mm256_set1_ps(sv[j])));
    _mm256_storeu_ps(sp + v * 8, _mm256_div_ps(mx, _mm256_set1_ps(kI16Max)));
    const __m256 inv = _mm256_and_ps(_mm256_div_ps(_mm256_set1_ps(kI16Max), mx),
                                     _mm256_cmp_ps(mx, _mm256_setzero_ps(), _CMP_GT_OQ));
    for (int q = 0; q < npad / 2; ++q) {
      const __m256 p0 = _mm256_mul_ps(_mm256_loadu_ps(s + 2 * q * kG), _mm256_set1_ps(sv[2 * q]));
      const __m256 p1 = _mm256_mul_ps(_mm256_loadu_ps(s + (2 * q + 1) * kG), _mm256_set1_ps(sv[2 * q + 1]));
      const __m256i lo = _mm256_cvtps_epi32(_mm256_mul_ps(p0, inv));  // round to nearest even, in [0, 32767]
      const __m256i hi = _mm256_cvtps_epi32(_mm256_mul_ps(p1, inv));
      _mm256_storeu_si256(reinterpret_cast<__m256i*>(pp + q * kG + v * 8),
                          _mm256_or_si256(lo, _mm256_slli_epi32(hi, 16)));
    }
  }
}

// o[r][c0 .. c0 + 16) = alpha[r]·o[r][..] + float(Σ_q dot2(vp[q·D + c0 ..], pp[q·16 + r]))·sp[r] for r < R.
template <int D, int R>
void pv_tile_i16(const uint32_t* pp, int npairs, const uint32_t* vp, int c0, const float* alpha,
                 const float* sp, float* o) {
  __m256i acc[R][2];
#pragma GCC unroll 4
  for (int r = 0; r < R; ++r) acc[r][0] = acc[r][1] = _mm256_setzero_si256();
  for (int q = 0; q < npairs; ++q) {
    const __m256i v0 = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(vp + q * D + c0));
    const __m256i v1 = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(vp + q * D + c0 + 8));
#pragma GCC unroll 4
    for (int r = 0; r < R; ++r) {
      const __m256i p = _mm256_set1_epi32(static_cast<int>(pp[q * kG + r]));
      acc[r][0] = madd_add(acc[r][0], v0, p);
      acc[r][1] = madd_add(acc[r][1], v1, p);
    }
  }
#pragma GCC unroll 4
  for (int r = 0; r < R; ++r) {
    const __m256 al = _mm256_set1_ps(alpha[r]), s = _mm256_set1_ps(sp[r]);
#pragma GCC unroll 2
    for (int c = 0; c < 2; ++c) {
      float* dst = o + r * D + c0 + c * 8;
      _mm256_storeu_ps(
          dst, _mm256_fmadd_ps(_mm256_cvtepi32_ps(acc[r][c]), s, _mm256_mul_ps(_mm256_loadu_ps(dst), al)));
    }
  }
}

// The products of FlashShapeI16Dot (attention_impl.h).
struct Tiles {
  static constexpr int kG = ::sure::kernels::detail::kG, kQK = ::sure::kernels::detail::kQK;
  template <int D>
  static void qk(const uint32_t* q, const int16_t* kb16, const float* sk, const float* sq, float qscale,
                 int npad, float* st) {
    const __m256 sqv[2] = {_mm256_mul_ps(_mm256_loadu_ps(sq), _mm256_set1_ps(qscale)),
                           _mm256_mul_ps(_mm256_loadu_ps(sq + 8), _mm256_set1_ps(qscale))};
    for (int j = 0; j < npad; j += kQK) qk_tile_i16<D>(q, kb16 + j * D, sk + j, sqv, st + j * kG);
  }
  static void pack_probs(const float* st, int npad, const float* sv, uint32_t* pp, float* sp) {
    pack_probs_i16(st, npad, sv, pp, sp);
  }
  template <int D>
  static void pv(const uint32_t* pp, int npad, const uint32_t* vp, const float* alpha, const float* sp,
                 float* og) {
    static_assert(D % 16 == 0 && kG % kPV == 0, "the PV tile");
    for (int c0 = 0; c0 < D; c0 += 16)
      for (int r = 0; r < kG; r += kPV)
        pv_tile_i16<D, kPV>(pp + r, npad / 2, vp, c0, alpha + r, sp + r, og + r * D);
  }
};

template <class S, int D>
using ShapeI16 = vmath::FlashShapeI16Dot<S, D, Tiles>;

}  // namespace

void attention_task__avx2i16(const AttentionArgs& a, const int64_t* key_start, int head, int64_t q0,
                             int64_t q1) {
  vmath::flash_task_any_dim<F32x8, ShapeI16>(a, key_start, head, q0, q1, "attention_task__avx2i16");
}

}  // namespace sure::kernels::detail
