// AVX512-VNNI flash attention on q8 K/V with int8 dot products (the variant of every q8 call at a fast
// head_dim on AVX512-VNNI CPUs): the numerics of attention_i8dot_neondot.cpp (Q rounded to int8 per query
// with the KV cache's quantiser, the probabilities with the value scale folded in rounded to the 256 steps of
// a byte per query and key block; exact int32 QKᵀ and PV sums; its error bounds) on the AVX-512 query group
// of 32 and
//
//   vpdpbusd acc, a, b:  acc.i32[l] += Σ_{k<4} a.u8[4l+k]·b.s8[4l+k]   (exact here)
//
// QKᵀ: a = Q made unsigned, u8 = q8 + 128 (16 queries × 4 dims), b = 4 dims of one key broadcast (the int8
//      key row as stored); the accumulators start at −128·Σ_d k8[j][d], taken at gather time, so that
//        St[j][i] = float(Σ_d q8[i][d]·k8[j][d]) · (sq_i·scale·log2e) · sk_j
//      (every partial sum within 256·255·128 < 2^31). Tile 6 keys × 32 queries = 12 accumulators; per 4
//      dims: 2 Q loads, 6 key broadcasts, 12 vpdpbusd (with 24 accumulators GCC 12 spills them).
// PV:  a = 4 probabilities of one query row broadcast (u8 as rounded, no offset), b = V transposed at gather
//      time (16 dims × 4 keys):
//        O[r][:] = alpha_r·O[r][:] + float(Σ_j u8[j][r]·v8[j][:]) · sp_r
//      (exact int32: 96·255·127 < 2^31), the same integer sum as neondot's s8 = u8 − 128 plus 128·Σ_j v8.
//      Tile 8 rows × 32 dims = 16 accumulators; per 4 keys: 2 V loads, 8 probability broadcasts, 16 vpdpbusd.
// The layouts: FlashShapeI8Dot (attention_impl.h).
#include "kernels/attention/attention_impl.h"
#include "kernels/math/x86_simd.h"

namespace sure::kernels::detail {
namespace {

using vmath::F32x16;

constexpr int kG = 32;           // the AVX-512 query group (FlashShape<F32x16, D>)
constexpr int kQK = 6, kPV = 8;  // keys per QK tile, query rows per PV tile

inline __m512i bcast4(const void* p) {
  int32_t w;
  std::memcpy(&w, p, 4);
  return _mm512_set1_epi32(w);
}

// st[k·32 + i] = float(kcorr[k] + Σ_c dot4(q[(c·32 + i)·4 ..], kb[k·D + 4c ..])) · sq[i]·sk[k] for the 6
// keys at kb.
template <int D>
void qk_tile_i8(const uint8_t* q, const int8_t* kb, const float* sk, const int32_t* kcorr, const __m512 sq[2],
                float* st) {
  __m512i acc[kQK][2];
#pragma GCC unroll 6
  for (int k = 0; k < kQK; ++k) acc[k][0] = acc[k][1] = _mm512_set1_epi32(kcorr[k]);
#pragma GCC unroll 2
  for (int c = 0; c < D / 4; ++c) {
    const __m512i q0 = _mm512_loadu_si512(q + c * 4 * kG), q1 = _mm512_loadu_si512(q + c * 4 * kG + 64);
#pragma GCC unroll 6
    for (int k = 0; k < kQK; ++k) {
      const __m512i kv = bcast4(kb + k * D + 4 * c);
      acc[k][0] = _mm512_dpbusd_epi32(acc[k][0], q0, kv);
      acc[k][1] = _mm512_dpbusd_epi32(acc[k][1], q1, kv);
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

// p'[j][r] = st[j·32 + r]·sv[j] rounded per row r to u8 = round(p' / sp[r]), sp[r] = max_j p'[j][r] / 255
// (0 for a row that sees no key of the block), in the P layout.
void pack_probs_u8(const float* st, int npad, const float* sv, uint8_t* pp, float* sp) {
  for (int v = 0; v < 2; ++v) {
    const float* s = st + v * 16;
    __m512 mx = _mm512_setzero_ps();
    for (int j = 0; j < npad; ++j)
      mx = _mm512_max_ps(mx, _mm512_mul_ps(_mm512_loadu_ps(s + j * kG), _mm512_set1_ps(sv[j])));
    _mm512_storeu_ps(sp + v * 16, _mm512_div_ps(mx, _mm512_set1_ps(255.f)));
    const __m512 inv = _mm512_maskz_div_ps(_mm512_cmp_ps_mask(mx, _mm512_setzero_ps(), _CMP_GT_OQ),
                                           _mm512_set1_ps(255.f), mx);
    for (int q = 0; q < npad / 4; ++q) {
      __m512i w = _mm512_setzero_si512();
#pragma GCC unroll 4
      for (int k = 0; k < 4; ++k) {  // round to nearest even, in [0, 255]; key k goes in byte k of a row
        const int j = 4 * q + k;
        const __m512 p = _mm512_mul_ps(_mm512_loadu_ps(s + j * kG), _mm512_set1_ps(sv[j]));
        w = _mm512_or_si512(w, _mm512_slli_epi32(_mm512_cvtps_epi32(_mm512_mul_ps(p, inv)), 8 * k));
      }
      _mm512_storeu_si512(pp + (q * kG + v * 16) * 4, w);
    }
  }
}

// o[r][c0 .. c0 + 32) = alpha[r]·o[r][..] + float(Σ_q dot4(pp[(q·32 + r)·4 ..], vt[(q·D + c0)·4 ..]))·sp[r]
// for r < R (o row stride D).
template <int D, int R>
void pv_tile_i8(const uint8_t* pp, int nquads, const int8_t* vt, int c0, const float* alpha, const float* sp,
                float* o) {
  __m512i acc[R][2];
#pragma GCC unroll 8
  for (int r = 0; r < R; ++r) acc[r][0] = acc[r][1] = _mm512_setzero_si512();
  for (int q = 0; q < nquads; ++q) {
    const __m512i v0 = _mm512_loadu_si512(vt + (q * D + c0) * 4);
    const __m512i v1 = _mm512_loadu_si512(vt + (q * D + c0 + 16) * 4);
#pragma GCC unroll 8
    for (int r = 0; r < R; ++r) {
      const __m512i p = bcast4(pp + (q * kG + r) * 4);
      acc[r][0] = _mm512_dpbusd_epi32(acc[r][0], p, v0);
      acc[r][1] = _mm512_dpbusd_epi32(acc[r][1], p, v1);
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

// The products of FlashShapeI8Dot (attention_impl.h).
struct Tiles {
  static constexpr int kG = ::sure::kernels::detail::kG, kQK = ::sure::kernels::detail::kQK;
  template <int D>
  static void qk(const uint8_t* q, const int8_t* kb, const float* sk, const int32_t* kcorr, const float* sq,
                 float qscale, int npad, float* st) {
    const __m512 sqv[2] = {_mm512_mul_ps(_mm512_loadu_ps(sq), _mm512_set1_ps(qscale)),
                           _mm512_mul_ps(_mm512_loadu_ps(sq + 16), _mm512_set1_ps(qscale))};
    for (int j = 0; j < npad; j += kQK) qk_tile_i8<D>(q, kb + j * D, sk + j, kcorr + j, sqv, st + j * kG);
  }
  static void pack_probs(const float* st, int npad, const float* sv, uint8_t* pp, float* sp) {
    pack_probs_u8(st, npad, sv, pp, sp);
  }
  template <int D>
  static void pv(const uint8_t* pp, int npad, const int8_t* vt, const float* alpha, const float* sp,
                 float* og) {
    static_assert(D % 32 == 0 && kG % kPV == 0, "the PV tile");
    for (int c0 = 0; c0 < D; c0 += 32)
      for (int r = 0; r < kG; r += kPV)
        pv_tile_i8<D, kPV>(pp + r * 4, npad / 4, vt, c0, alpha + r, sp + r, og + r * D);
  }
};

template <class S, int D>
using ShapeI8 = vmath::FlashShapeI8Dot<S, D, Tiles>;

}  // namespace

void attention_task__avx512vnni_i8(const AttentionArgs& a, const int64_t* key_start, int head, int64_t q0,
                                   int64_t q1) {
  vmath::flash_task_any_dim<F32x16, ShapeI8>(a, key_start, head, q0, q1, "attention_task__avx512vnni_i8");
}

}  // namespace sure::kernels::detail
