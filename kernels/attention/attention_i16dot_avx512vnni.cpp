// AVX512-VNNI flash attention on q8 K/V with int16 dot products (listed after attention_i8dot__avx512vnni,
// so it runs when forced: SURE_KERNELS=attention_i16dot__avx512vnni): attention_i16dot_avx2.cpp's numerics (Q and the probabilities rounded to
// int16 per query, resp. per query and key block; exact int32 QKᵀ and PV sums; the same layouts of K and V)
// on the AVX-512 query group of 32 and
//
//   vpdpwssd acc, a, b:  acc.i32[l] += a.i16[2l]·b.i16[2l] + a.i16[2l+1]·b.i16[2l+1]   (exact)
//
// which fuses AVX2's vpmaddwd and add. Tiles: QK 6 keys × 32 queries = 12 accumulators (per dim pair: 2 Q
// loads, 6 key-pair broadcasts, 12 vpdpwssd); PV 8 rows × 32 dims = 16 accumulators (per key pair: 2 V
// loads, 8 probability-pair broadcasts, 16 vpdpwssd). The error bounds are attention_i16dot_avx2.cpp's.
//
// Layouts (the flash_task buffers, read as 16-bit pairs):
//   Q (per group)  uint32 at p·32 + i: q16[i][2p] | q16[i][2p+1] << 16; then sq_i (fp32) at D/2·32 + i
//   K (per block)  int16 at j·D + d; sk_j (fp32) at float offset BK·D/2
//   V (per block)  int16 at ((j/2)·D + d)·2 + j%2; sv_j (fp32) at float offset BK·D/2
//   P (per group)  uint32 at q·32 + r: p16[2q][r] | p16[2q+1][r] << 16; sp_r on the stack
#include "kernels/attention/attention_impl.h"
#include "kernels/math/x86_simd.h"

namespace sure::kernels::detail {
namespace {

using vmath::F32x16;
using vmath::kI16Max;

constexpr int kG = 32;           // the AVX-512 query group (FlashShape<F32x16, D>)
constexpr int kQK = 6, kPV = 8;  // keys per QK tile, query rows per PV tile

inline __m512i madd_add(__m512i acc, __m512i a, __m512i b) {
  return _mm512_dpwssd_epi32(acc, a, b);
}

// st[k·32 + i] = float(Σ_p dot2(q[p·32 + i], kb[k·D + 2p ..])) · sq[i]·sk[k] for the 6 keys at kb.
template <int D>
void qk_tile_i16(const uint32_t* q, const int16_t* kb, const float* sk, const __m512 sq[2], float* st) {
  __m512i acc[kQK][2];
#pragma GCC unroll 6
  for (int k = 0; k < kQK; ++k) acc[k][0] = acc[k][1] = _mm512_setzero_si512();
#pragma GCC unroll 2
  for (int p = 0; p < D / 2; ++p) {
    const __m512i q0 = _mm512_loadu_si512(q + p * kG);
    const __m512i q1 = _mm512_loadu_si512(q + p * kG + 16);
#pragma GCC unroll 6
    for (int k = 0; k < kQK; ++k) {
      int32_t pair;
      std::memcpy(&pair, kb + k * D + 2 * p, 4);
      const __m512i kv = _mm512_set1_epi32(pair);
      acc[k][0] = madd_add(acc[k][0], q0, kv);
      acc[k][1] = madd_add(acc[k][1], q1, kv);
    }
  }
#pragma GCC unroll 6
  for (int k = 0; k < kQK; ++k) {
    const __m512 s = _mm512_set1_ps(sk[k]);
#pragma GCC unroll 2
    for (int v = 0; v < 2; ++v)
      _mm512_storeu_ps(st + k * kG + v * 16,
                       _mm512_mul_ps(_mm512_cvtepi32_ps(acc[k][v]), _mm512_mul_ps(sq[v], s)));
  }
}

// p'[j][r] = st[j·32 + r]·sv[j] rounded per row r to int16 pairs pp[q·32 + r] (keys 2q, 2q+1) with the
// row's scale sp[r] = max_j p'[j][r] / 32767 (0 for a row that sees no key of the block).
void pack_probs_i16(const float* st, int npad, const float* sv, uint32_t* pp, float* sp) {
  for (int v = 0; v < 2; ++v) {
    const float* s = st + v * 16;
    __m512 mx = _mm512_setzero_ps();
    for (int j = 0; j < npad; ++j)
      mx = _mm512_max_ps(mx, _mm512_mul_ps(_mm512_loadu_ps(s + j * kG), _mm512_set1_ps(sv[j])));
    _mm512_storeu_ps(sp + v * 16, _mm512_div_ps(mx, _mm512_set1_ps(kI16Max)));
    const __m512 inv = _mm512_maskz_div_ps(_mm512_cmp_ps_mask(mx, _mm512_setzero_ps(), _CMP_GT_OQ),
                                           _mm512_set1_ps(kI16Max), mx);
    for (int q = 0; q < npad / 2; ++q) {
      const __m512 p0 = _mm512_mul_ps(_mm512_loadu_ps(s + 2 * q * kG), _mm512_set1_ps(sv[2 * q]));
      const __m512 p1 = _mm512_mul_ps(_mm512_loadu_ps(s + (2 * q + 1) * kG), _mm512_set1_ps(sv[2 * q + 1]));
      const __m512i lo = _mm512_cvtps_epi32(_mm512_mul_ps(p0, inv));  // round to nearest even, in [0, 32767]
      const __m512i hi = _mm512_cvtps_epi32(_mm512_mul_ps(p1, inv));
      _mm512_storeu_si512(pp + q * kG + v * 16, _mm512_or_si512(lo, _mm512_slli_epi32(hi, 16)));
    }
  }
}

// o[r][c0 .. c0 + 32) = alpha[r]·o[r][..] + float(Σ_q dot2(vp[q·D + c0 ..], pp[q·32 + r]))·sp[r] for r < R.
template <int D, int R>
void pv_tile_i16(const uint32_t* pp, int npairs, const uint32_t* vp, int c0, const float* alpha,
                 const float* sp, float* o) {
  __m512i acc[R][2];
#pragma GCC unroll 8
  for (int r = 0; r < R; ++r) acc[r][0] = acc[r][1] = _mm512_setzero_si512();
  for (int q = 0; q < npairs; ++q) {
    const __m512i v0 = _mm512_loadu_si512(vp + q * D + c0);
    const __m512i v1 = _mm512_loadu_si512(vp + q * D + c0 + 16);
#pragma GCC unroll 8
    for (int r = 0; r < R; ++r) {
      const __m512i p = _mm512_set1_epi32(static_cast<int>(pp[q * kG + r]));
      acc[r][0] = madd_add(acc[r][0], v0, p);
      acc[r][1] = madd_add(acc[r][1], v1, p);
    }
  }
#pragma GCC unroll 8
  for (int r = 0; r < R; ++r) {
    const __m512 al = _mm512_set1_ps(alpha[r]), s = _mm512_set1_ps(sp[r]);
#pragma GCC unroll 2
    for (int c = 0; c < 2; ++c) {
      float* dst = o + r * D + c0 + c * 16;
      _mm512_storeu_ps(
          dst, _mm512_fmadd_ps(_mm512_cvtepi32_ps(acc[r][c]), s, _mm512_mul_ps(_mm512_loadu_ps(dst), al)));
    }
  }
}

// The products of FlashShapeI16Dot (attention_impl.h).
struct Tiles {
  static constexpr int kG = ::sure::kernels::detail::kG, kQK = ::sure::kernels::detail::kQK;
  template <int D>
  static void qk(const uint32_t* q, const int16_t* kb16, const float* sk, const float* sq, float qscale,
                 int npad, float* st) {
    const __m512 sqv[2] = {_mm512_mul_ps(_mm512_loadu_ps(sq), _mm512_set1_ps(qscale)),
                           _mm512_mul_ps(_mm512_loadu_ps(sq + 16), _mm512_set1_ps(qscale))};
    for (int j = 0; j < npad; j += kQK) qk_tile_i16<D>(q, kb16 + j * D, sk + j, sqv, st + j * kG);
  }
  static void pack_probs(const float* st, int npad, const float* sv, uint32_t* pp, float* sp) {
    pack_probs_i16(st, npad, sv, pp, sp);
  }
  template <int D>
  static void pv(const uint32_t* pp, int npad, const uint32_t* vp, const float* alpha, const float* sp,
                 float* og) {
    static_assert(D % 32 == 0 && kG % kPV == 0, "the PV tile");
    for (int c0 = 0; c0 < D; c0 += 32)
      for (int r = 0; r < kG; r += kPV)
        pv_tile_i16<D, kPV>(pp + r, npad / 2, vp, c0, alpha + r, sp + r, og + r * D);
  }
};

template <class S, int D>
using ShapeI16 = vmath::FlashShapeI16Dot<S, D, Tiles>;

}  // namespace

void attention_task__avx512vnni(const AttentionArgs& a, const int64_t* key_start, int head, int64_t q0,
                                int64_t q1) {
  vmath::flash_task_any_dim<F32x16, ShapeI16>(a, key_start, head, q0, q1, "attention_task__avx512vnni");
}

}  // namespace sure::kernels::detail
