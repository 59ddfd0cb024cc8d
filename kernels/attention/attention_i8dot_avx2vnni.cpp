// AVX-VNNI flash attention on q8 K/V with int8 dot products (the variant of every q8 call at a fast head_dim
// on CPUs with AVX-VNNI but no AVX512-VNNI): attention_i8dot_avx512vnni.cpp's numerics, layouts and error
// bounds on the AVX2 query group of 16 and the VEX form of vpdpbusd (8 int32 lanes). Tiles: QK 6 keys × 16
// queries = 12 accumulators (per 4 dims: 2 Q loads, 6 key broadcasts, 12 vpdpbusd); PV 4 rows × 16 dims = 8
// accumulators (per 4 keys: 2 V loads, 4 probability broadcasts, 8 vpdpbusd). A block's npad keys are a
// multiple of 6: the probabilities of its last quad past npad are zero, as are V's rows there.
#include "kernels/attention/attention_impl.h"
#include "kernels/math/x86_simd.h"

namespace sure::kernels::detail {
namespace {

using vmath::F32x8;

constexpr int kG = 16;           // the AVX2 query group (FlashShape<F32x8, D>)
constexpr int kQK = 6, kPV = 4;  // keys per QK tile, query rows per PV tile

inline __m256i bcast4(const void* p) {
  int32_t w;
  std::memcpy(&w, p, 4);
  return _mm256_set1_epi32(w);
}
inline __m256i load(const void* p) {
  return _mm256_loadu_si256(static_cast<const __m256i*>(p));
}

// st[k·16 + i] = float(kcorr[k] + Σ_c dot4(q[(c·16 + i)·4 ..], kb[k·D + 4c ..])) · sq[i]·sk[k] for the 6
// keys at kb.
template <int D>
void qk_tile_i8(const uint8_t* q, const int8_t* kb, const float* sk, const int32_t* kcorr, const __m256 sq[2],
                float* st) {
  __m256i acc[kQK][2];
#pragma GCC unroll 6
  for (int k = 0; k < kQK; ++k) acc[k][0] = acc[k][1] = _mm256_set1_epi32(kcorr[k]);
#pragma GCC unroll 2
  for (int c = 0; c < D / 4; ++c) {
    const __m256i q0 = load(q + c * 4 * kG), q1 = load(q + c * 4 * kG + 32);
#pragma GCC unroll 6
    for (int k = 0; k < kQK; ++k) {
      const __m256i kv = bcast4(kb + k * D + 4 * c);
      acc[k][0] = _mm256_dpbusd_avx_epi32(acc[k][0], q0, kv);
      acc[k][1] = _mm256_dpbusd_avx_epi32(acc[k][1], q1, kv);
    }
  }
#pragma GCC unroll 6
  for (int k = 0; k < kQK; ++k) {
    const __m256 s = _mm256_set1_ps(sk[k]);
#pragma GCC unroll 2
    for (int v = 0; v < 2; ++v)
      _mm256_storeu_ps(st + k * kG + v * 8,
                       _mm256_mul_ps(_mm256_cvtepi32_ps(acc[k][v]), _mm256_mul_ps(sq[v], s)));
  }
}

// p'[j][r] = st[j·16 + r]·sv[j] rounded per row r to u8 = round(p' / sp[r]), sp[r] = max_j p'[j][r] / 255
// (0 for a row that sees no key of the block), in the P layout; keys npad .. the next multiple of 4 are 0.
void pack_probs_u8(const float* st, int npad, const float* sv, uint8_t* pp, float* sp) {
  for (int v = 0; v < 2; ++v) {
    const float* s = st + v * 8;
    __m256 mx = _mm256_setzero_ps();
    for (int j = 0; j < npad; ++j)
      mx = _mm256_max_ps(mx, _mm256_mul_ps(_mm256_loadu_ps(s + j * kG), _mm256_set1_ps(sv[j])));
    _mm256_storeu_ps(sp + v * 8, _mm256_div_ps(mx, _mm256_set1_ps(255.f)));
    const __m256 inv = _mm256_and_ps(_mm256_div_ps(_mm256_set1_ps(255.f), mx),
                                     _mm256_cmp_ps(mx, _mm256_setzero_ps(), _CMP_GT_OQ));
    for (int q = 0; q < (npad + 3) / 4; ++q) {
      __m256i w = _mm256_setzero_si256();
      const int nk = std::min(4, npad - 4 * q);
      for (int k = 0; k < nk; ++k) {  // round to nearest even, in [0, 255]
        const int j = 4 * q + k;
        const __m256 p = _mm256_mul_ps(_mm256_loadu_ps(s + j * kG), _mm256_set1_ps(sv[j]));
        w = _mm256_or_si256(w, _mm256_slli_epi32(_mm256_cvtps_epi32(_mm256_mul_ps(p, inv)), 8 * k));
      }
      _mm256_storeu_si256(reinterpret_cast<__m256i*>(pp + (q * kG + v * 8) * 4), w);
    }
  }
}

// o[r][c0 .. c0 + 16) = alpha[r]·o[r][..] + float(Σ_q dot4(pp[(q·16 + r)·4 ..], vt[(q·D + c0)·4 ..]))·sp[r]
// for r < R (o row stride D).
template <int D, int R>
void pv_tile_i8(const uint8_t* pp, int nquads, const int8_t* vt, int c0, const float* alpha, const float* sp,
                float* o) {
  __m256i acc[R][2];
#pragma GCC unroll 4
  for (int r = 0; r < R; ++r) acc[r][0] = acc[r][1] = _mm256_setzero_si256();
  for (int q = 0; q < nquads; ++q) {
    const __m256i v0 = load(vt + (q * D + c0) * 4), v1 = load(vt + (q * D + c0 + 8) * 4);
#pragma GCC unroll 4
    for (int r = 0; r < R; ++r) {
      const __m256i p = bcast4(pp + (q * kG + r) * 4);
      acc[r][0] = _mm256_dpbusd_avx_epi32(acc[r][0], p, v0);
      acc[r][1] = _mm256_dpbusd_avx_epi32(acc[r][1], p, v1);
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

// The products of FlashShapeI8Dot (attention_impl.h).
struct Tiles {
  static constexpr int kG = ::sure::kernels::detail::kG, kQK = ::sure::kernels::detail::kQK;
  template <int D>
  static void qk(const uint8_t* q, const int8_t* kb, const float* sk, const int32_t* kcorr, const float* sq,
                 float qscale, int npad, float* st) {
    const __m256 sqv[2] = {_mm256_mul_ps(_mm256_loadu_ps(sq), _mm256_set1_ps(qscale)),
                           _mm256_mul_ps(_mm256_loadu_ps(sq + 8), _mm256_set1_ps(qscale))};
    for (int j = 0; j < npad; j += kQK) qk_tile_i8<D>(q, kb + j * D, sk + j, kcorr + j, sqv, st + j * kG);
  }
  static void pack_probs(const float* st, int npad, const float* sv, uint8_t* pp, float* sp) {
    pack_probs_u8(st, npad, sv, pp, sp);
  }
  template <int D>
  static void pv(const uint8_t* pp, int npad, const int8_t* vt, const float* alpha, const float* sp,
                 float* og) {
    static_assert(D % 16 == 0 && kG % kPV == 0, "the PV tile");
    for (int c0 = 0; c0 < D; c0 += 16)
      for (int r = 0; r < kG; r += kPV)
        pv_tile_i8<D, kPV>(pp + r * 4, (npad + 3) / 4, vt, c0, alpha + r, sp + r, og + r * D);
  }
};

template <class S, int D>
using ShapeI8 = vmath::FlashShapeI8Dot<S, D, Tiles>;

}  // namespace

void attention_task__avx2vnni_i8(const AttentionArgs& a, const int64_t* key_start, int head, int64_t q0,
                                 int64_t q1) {
  vmath::flash_task_any_dim<F32x8, ShapeI8>(a, key_start, head, q0, q1, "attention_task__avx2vnni_i8");
}

}  // namespace sure::kernels::detail
