// Thin fp32 vector wrappers so one algorithm template serves every width: F32x16 (AVX-512, masked tails),
// F32x8 (AVX2 + FMA, maskload/maskstore tails) and F32x4 (aarch64 NEON, buffered tails). Include only from
// the *_avx2.cpp / *_avx512.cpp / *_neon*.cpp files; like
// vmath.h, everything sits in an inline namespace named after the ISA, so templates instantiated in files
// compiled with different -m flags never share a symbol.
//
// Reductions use a fixed lane order (halves folded pairwise), so a given width always gives the same bits.
#pragma once

#if defined(__x86_64__)
#include "kernels/math/x86_simd.h"
#elif defined(__aarch64__)
#include <arm_neon.h>
#endif

#include <cstdint>

#include "kernels/math/vmath.h"

namespace sure::kernels::vmath {
inline namespace SURE_VMATH_NS {

#if defined(SURE_X86_AVX512)
struct F32x16 {
  using V = __m512;
  static constexpr int W = 16;
  static __mmask16 tail_mask(int64_t n) { return static_cast<__mmask16>((1u << n) - 1); }  // 0 <= n < 16
  static V load(const float* p) { return _mm512_loadu_ps(p); }
  static V loadn(const float* p, int64_t n) { return _mm512_maskz_loadu_ps(tail_mask(n), p); }  // zero fill
  static void store(float* p, V v) { _mm512_storeu_ps(p, v); }
  static void storen(float* p, V v, int64_t n) { _mm512_mask_storeu_ps(p, tail_mask(n), v); }
  static V set1(float v) { return _mm512_set1_ps(v); }
  static V zero() { return _mm512_setzero_ps(); }
  static V add(V a, V b) { return _mm512_add_ps(a, b); }
  static V sub(V a, V b) { return _mm512_sub_ps(a, b); }
  static V mul(V a, V b) { return _mm512_mul_ps(a, b); }
  static V fma(V a, V b, V c) { return _mm512_fmadd_ps(a, b, c); }    // a·b + c
  static V fnma(V a, V b, V c) { return _mm512_fnmadd_ps(a, b, c); }  // c − a·b
  static V max(V a, V b) { return _mm512_max_ps(a, b); }
  static V exp(V x) { return exp16(x); }
  static V exp2(V x) { return exp2_16(x); }
  static V keepn(V v, int64_t n) { return _mm512_maskz_mov_ps(tail_mask(n), v); }  // lanes >= n -> 0
  // (p0, p0, p1, p1, ...) from min(npairs, 8) values; lanes past the pairs are 0.
  static V load_dup_pairs(const float* p, int64_t npairs) {
    const __m512 v = _mm512_maskz_loadu_ps(tail_mask(npairs < 8 ? npairs : 8), p);
    return _mm512_permutexvar_ps(_mm512_setr_epi32(0, 0, 1, 1, 2, 2, 3, 3, 4, 4, 5, 5, 6, 6, 7, 7), v);
  }
  static V swap_pairs(V v) { return _mm512_permute_ps(v, 0xB1); }           // (v1, v0, v3, v2, ...)
  static V fmaddsub(V a, V b, V c) { return _mm512_fmaddsub_ps(a, b, c); }  // even: a·b − c, odd: a·b + c
  // Lanes beyond n of a tail load are zero; for max use a −inf fill.
  static V loadn_fill(const float* p, int64_t n, float fill) {
    return _mm512_mask_loadu_ps(_mm512_set1_ps(fill), tail_mask(n), p);
  }
  static float reduce_add(V v) {
    __m256 h = _mm256_add_ps(_mm512_extractf32x8_ps(v, 0), _mm512_extractf32x8_ps(v, 1));
    __m128 q = _mm_add_ps(_mm256_castps256_ps128(h), _mm256_extractf128_ps(h, 1));
    q = _mm_add_ps(q, _mm_movehl_ps(q, q));
    q = _mm_add_ss(q, _mm_movehdup_ps(q));
    return _mm_cvtss_f32(q);
  }
  static float reduce_max(V v) {
    __m256 h = _mm256_max_ps(_mm512_extractf32x8_ps(v, 0), _mm512_extractf32x8_ps(v, 1));
    __m128 q = _mm_max_ps(_mm256_castps256_ps128(h), _mm256_extractf128_ps(h, 1));
    q = _mm_max_ps(q, _mm_movehl_ps(q, q));
    q = _mm_max_ss(q, _mm_movehdup_ps(q));
    return _mm_cvtss_f32(q);
  }
};
#endif  // SURE_X86_AVX512

#if defined(__AVX2__) && defined(__FMA__)
struct F32x8 {
  using V = __m256;
  static constexpr int W = 8;
  static __m256i tail_mask(int64_t n) {  // lanes < n set, 0 <= n < 8
    return _mm256_cmpgt_epi32(_mm256_set1_epi32(static_cast<int>(n)),
                              _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7));
  }
  static V load(const float* p) { return _mm256_loadu_ps(p); }
  static V loadn(const float* p, int64_t n) { return _mm256_maskload_ps(p, tail_mask(n)); }
  static void store(float* p, V v) { _mm256_storeu_ps(p, v); }
  static void storen(float* p, V v, int64_t n) { _mm256_maskstore_ps(p, tail_mask(n), v); }
  static V set1(float v) { return _mm256_set1_ps(v); }
  static V zero() { return _mm256_setzero_ps(); }
  static V add(V a, V b) { return _mm256_add_ps(a, b); }
  static V sub(V a, V b) { return _mm256_sub_ps(a, b); }
  static V mul(V a, V b) { return _mm256_mul_ps(a, b); }
  static V fma(V a, V b, V c) { return _mm256_fmadd_ps(a, b, c); }
  static V fnma(V a, V b, V c) { return _mm256_fnmadd_ps(a, b, c); }
  static V max(V a, V b) { return _mm256_max_ps(a, b); }
  static V exp(V x) { return exp8(x); }
  static V exp2(V x) { return exp2_8(x); }
  static V keepn(V v, int64_t n) { return _mm256_and_ps(v, _mm256_castsi256_ps(tail_mask(n))); }
  static V load_dup_pairs(const float* p, int64_t npairs) {
    const __m256 v = _mm256_maskload_ps(p, tail_mask(npairs < 4 ? npairs : 4));
    return _mm256_permutevar8x32_ps(v, _mm256_setr_epi32(0, 0, 1, 1, 2, 2, 3, 3));
  }
  static V swap_pairs(V v) { return _mm256_permute_ps(v, 0xB1); }
  static V fmaddsub(V a, V b, V c) { return _mm256_fmaddsub_ps(a, b, c); }
  static V loadn_fill(const float* p, int64_t n, float fill) {
    const __m256i m = tail_mask(n);
    return _mm256_blendv_ps(_mm256_set1_ps(fill), _mm256_maskload_ps(p, m), _mm256_castsi256_ps(m));
  }
  static float reduce_add(V v) {
    __m128 q = _mm_add_ps(_mm256_castps256_ps128(v), _mm256_extractf128_ps(v, 1));
    q = _mm_add_ps(q, _mm_movehl_ps(q, q));
    q = _mm_add_ss(q, _mm_movehdup_ps(q));
    return _mm_cvtss_f32(q);
  }
  static float reduce_max(V v) {
    __m128 q = _mm_max_ps(_mm256_castps256_ps128(v), _mm256_extractf128_ps(v, 1));
    q = _mm_max_ps(q, _mm_movehl_ps(q, q));
    q = _mm_max_ss(q, _mm_movehdup_ps(q));
    return _mm_cvtss_f32(q);
  }
};
#endif  // __AVX2__ && __FMA__

#if defined(__ARM_NEON) && defined(__aarch64__)
// NEON (float32x4_t). Tails go through a small zero-filled buffer (NEON has no masked load/store); the
// reductions fold the halves pairwise like the x86 forms.
struct F32x4 {
  using V = float32x4_t;
  static constexpr int W = 4;
  static V load(const float* p) { return vld1q_f32(p); }
  static V loadn_fill(const float* p, int64_t n, float fill) {  // 0 <= n < 4
    float b[4] = {fill, fill, fill, fill};
    for (int64_t i = 0; i < n; ++i) b[i] = p[i];
    return vld1q_f32(b);
  }
  static V loadn(const float* p, int64_t n) { return loadn_fill(p, n, 0.0f); }
  static void store(float* p, V v) { vst1q_f32(p, v); }
  static void storen(float* p, V v, int64_t n) {
    float b[4];
    vst1q_f32(b, v);
    for (int64_t i = 0; i < n; ++i) p[i] = b[i];
  }
  static V set1(float v) { return vdupq_n_f32(v); }
  static V zero() { return vdupq_n_f32(0.0f); }
  static V add(V a, V b) { return vaddq_f32(a, b); }
  static V sub(V a, V b) { return vsubq_f32(a, b); }
  static V mul(V a, V b) { return vmulq_f32(a, b); }
  static V fma(V a, V b, V c) { return vfmaq_f32(c, a, b); }   // a·b + c
  static V fnma(V a, V b, V c) { return vfmsq_f32(c, a, b); }  // c − a·b
  static V max(V a, V b) { return vmaxq_f32(a, b); }
  static V exp(V x) { return exp4(x); }
  static V exp2(V x) { return exp2_4(x); }
  static V keepn(V v, int64_t n) {  // lanes >= n -> 0
    const int32x4_t lane = {0, 1, 2, 3};
    return vreinterpretq_f32_u32(
        vandq_u32(vreinterpretq_u32_f32(v), vcltq_s32(lane, vdupq_n_s32(static_cast<int32_t>(n)))));
  }
  static V load_dup_pairs(const float* p, int64_t npairs) {  // (p0, p0, p1, p1) from min(npairs, 2) values
    const float p0 = npairs > 0 ? p[0] : 0.0f, p1 = npairs > 1 ? p[1] : 0.0f;
    return vcombine_f32(vdup_n_f32(p0), vdup_n_f32(p1));
  }
  static V swap_pairs(V v) { return vrev64q_f32(v); }  // (v1, v0, v3, v2)
  static V fmaddsub(V a, V b, V c) {                   // even: a·b − c, odd: a·b + c (one rounding each)
    const float32x4_t sign = {-1.0f, 1.0f, -1.0f, 1.0f};
    return vfmaq_f32(vmulq_f32(c, sign), a, b);
  }
  static float reduce_add(V v) {
    const float32x2_t h = vadd_f32(vget_low_f32(v), vget_high_f32(v));
    return vget_lane_f32(h, 0) + vget_lane_f32(h, 1);
  }
  static float reduce_max(V v) {
    const float32x2_t h = vmax_f32(vget_low_f32(v), vget_high_f32(v));
    return vget_lane_f32(vpmax_f32(h, h), 0);
  }
};
#endif  // __ARM_NEON && __aarch64__

}  // namespace SURE_VMATH_NS
}  // namespace sure::kernels::vmath
