// Vectorised math for kernel files: exp, exp2, erf, tanh, sigmoid (and GELU / SiLU built on them), fp32,
// branch-free, plus map16 / map8 / map4 to apply one of them over an array with a masked / buffered tail.
//
// Include from *_avx2.cpp (8-wide __m256 functions, need AVX2 + FMA), *_avx512.cpp (16-wide __m512
// functions, need AVX-512F) or *_neon.cpp (4-wide float32x4_t, aarch64); the sections are selected by the
// compiler's ISA macros. Everything lives in an inline namespace named after the ISA, so the same inline
// function compiled with different -m flags never collides at link time.
//
// Algorithms and maximum errors, measured against double precision over dense samples of all floats in range
// (tests/kernels/test_activation.cpp enforces the bounds). The same polynomials and operation order are used
// at both widths, so AVX2 and AVX-512 give bit-identical results.
//   exp(x)      x = n·ln2 + r, |r| <= ln2/2 (Cody–Waite split of ln2), e^r = 1 + r + r²·P4(r) (fit error
//               3.1e-9 relative), result = e^r·2^n with one rounding, so subnormal results are right.
//               0.98 ulp on [-87.3, 88.7] (bound 2 ulp); x > 88.72 -> +inf, x < -103.97 -> 0, NaN -> NaN.
//   exp2(x)     n = round(x), f = x − n, 2^f = 1 + f·P5(f) (fit error 2.0e-9), scaled by 2^n as exp.
//               0.93 ulp (bound 2 ulp). For softmax code that folds log2(e) into its inputs.
//   erf(x)      |x| <= 0.921875: x + x·P5(x²) (fit error 1.6e-8 relative); above: ±(1 − exp(Q9(|x|))),
//               Q9(t) ≈ log(erfc(t)) with zero constant term on [0.921875, 4] (fit error 5e-8 in the
//               exponent); |x| >= 4 gives ±1 (erfc(4) < ulp(1)/2). 1.21 ulp and 7.2e-8 absolute
//               (bounds 2 ulp, 1.2e-7). NaN -> NaN.
//   tanh(x)     |x| <= 0.625: x + x·s·P4(s), s = x² (fit error 4.4e-9); above: ±(1 − 2/(exp(2|x|) + 1)).
//               1.27 ulp (bound 3 ulp); saturates to ±1; tanh(−0) = −0; NaN -> NaN.
//   sigmoid(x)  1 / (1 + exp(−x)) with an exact division: 2.36 ulp (bound 3 ulp); saturates to 0 / 1.
//   gelu(x)     0.5·x·(1 + erf(x/√2)), exact-erf GELU in PyTorch's operation order. Absolute error
//               <= 0.5·|x|·err(erf) + 1 ulp: the relative error grows for x << −3, where 1 + erf cancels
//               (as in any fp32 evaluation of this formula).
//   silu(x)     x / (1 + exp(−x)).
// The coefficients were fitted for this file (Lawson-weighted least squares in long double).
#pragma once

#if defined(__x86_64__)
#include "kernels/math/x86_simd.h"
#elif defined(__aarch64__)
#include <arm_neon.h>
#endif

#include <cstdint>

#if defined(SURE_X86_AVX512) && defined(SURE_X86_AVX512VNNI)
#define SURE_VMATH_NS avx512vnni
#elif defined(SURE_X86_AVX512)
#define SURE_VMATH_NS avx512
#elif defined(__AVX2__)
#define SURE_VMATH_NS avx2
#elif defined(__ARM_FEATURE_BF16_VECTOR_ARITHMETIC)
#define SURE_VMATH_NS neonbf16
#elif defined(__ARM_FEATURE_DOTPROD)
#define SURE_VMATH_NS neondot
#elif defined(__ARM_NEON)
#define SURE_VMATH_NS neon
#else
#define SURE_VMATH_NS baseline
#endif

namespace sure::kernels::vmath {
inline namespace SURE_VMATH_NS {

// Polynomial coefficients shared by every width.
namespace coef {
inline constexpr float kLog2e = 1.44269504088896341f;
inline constexpr float kLn2Hi = 0.693359375f;     // 9 significant bits: n·kLn2Hi is exact for |n| < 2^15
inline constexpr float kLn2Lo = -2.12194440e-4f;  // ln2 − kLn2Hi
inline constexpr float kExpLo = -104.0f;          // below: result 0 (exp(-103.97) < min subnormal / 2)
inline constexpr float kExpHi = 89.0f;            // above: result +inf (exp(88.73) > FLT_MAX)
// e^r = 1 + r + r²·(e0 + e1 r + e2 r² + e3 r³ + e4 r⁴)
inline constexpr float kExp[5] = {4.9999993452e-01f, 1.6666520690e-01f, 4.1668387367e-02f, 8.3687098426e-03f,
                                  1.3814612984e-03f};
// 2^f = 1 + f·(p0 + p1 f + ... + p5 f⁵), |f| <= 1/2
inline constexpr float kExp2[6] = {6.9314720286e-01f, 2.4022647914e-01f, 5.5503324710e-02f,
                                   9.6184373583e-03f, 1.3398874446e-03f, 1.5353361817e-04f};
inline constexpr float kExp2Lo = -151.0f, kExp2Hi = 129.0f;
// erf(x) = x + x·(s0 + s1 x² + ... + s5 x¹⁰) for |x| <= kErfSplit
inline constexpr float kErfSplit = 0.921875f;
inline constexpr float kErfSmall[6] = {1.2837914958e-01f,  -3.7612493732e-01f, 1.1281816460e-01f,
                                       -2.6766624079e-02f, 4.9931894431e-03f,  -5.9908929923e-04f};
// log(erfc(t)) = t·(l1 + l2 t + ... + l9 t⁸) for kErfSplit < t <= kErfMax
inline constexpr float kErfMax = 4.0f;
inline constexpr float kErfLarge[9] = {-1.1287564755e+00f, -6.3474947737e-01f, -1.0681907481e-01f,
                                       2.4159039883e-02f,  -3.7459596577e-03f, 3.0285649786e-04f,
                                       7.2420912691e-06f,  -3.8568886476e-06f, 2.4573885231e-07f};
// tanh(x) = x + x·s·(t0 + t1 s + ... + t4 s⁴), s = x², |x| <= kTanhSplit
inline constexpr float kTanhSplit = 0.625f;
inline constexpr float kTanh[5] = {-3.3333281942e-01f, 1.3331442200e-01f, -5.3739715218e-02f,
                                   2.0639087645e-02f, -5.7049874157e-03f};
inline constexpr float kInvSqrt2 = 0.70710678118654752f;
}  // namespace coef

#if defined(SURE_X86_AVX512)
inline __m512 exp16(__m512 x) {
  using namespace coef;
  // max(lo, x) / min(hi, .) keep NaN (the second operand is returned when either is NaN).
  x = _mm512_min_ps(_mm512_set1_ps(kExpHi), _mm512_max_ps(_mm512_set1_ps(kExpLo), x));
  const __m512 n = _mm512_roundscale_ps(_mm512_mul_ps(x, _mm512_set1_ps(kLog2e)),
                                        _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC);
  __m512 r = _mm512_fnmadd_ps(n, _mm512_set1_ps(kLn2Hi), x);
  r = _mm512_fnmadd_ps(n, _mm512_set1_ps(kLn2Lo), r);
  __m512 p = _mm512_set1_ps(kExp[4]);
  p = _mm512_fmadd_ps(p, r, _mm512_set1_ps(kExp[3]));
  p = _mm512_fmadd_ps(p, r, _mm512_set1_ps(kExp[2]));
  p = _mm512_fmadd_ps(p, r, _mm512_set1_ps(kExp[1]));
  p = _mm512_fmadd_ps(p, r, _mm512_set1_ps(kExp[0]));
  const __m512 r2 = _mm512_mul_ps(r, r);
  const __m512 e = _mm512_add_ps(_mm512_fmadd_ps(p, r2, r), _mm512_set1_ps(1.0f));
  return _mm512_scalef_ps(e, n);
}

inline __m512 exp2_16(__m512 x) {
  using namespace coef;
  x = _mm512_min_ps(_mm512_set1_ps(kExp2Hi), _mm512_max_ps(_mm512_set1_ps(kExp2Lo), x));
  const __m512 n = _mm512_roundscale_ps(x, _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC);
  const __m512 f = _mm512_sub_ps(x, n);
  __m512 p = _mm512_set1_ps(kExp2[5]);
  for (int i = 4; i >= 0; --i) p = _mm512_fmadd_ps(p, f, _mm512_set1_ps(kExp2[i]));
  return _mm512_scalef_ps(_mm512_fmadd_ps(p, f, _mm512_set1_ps(1.0f)), n);
}

inline __m512 erf16(__m512 x) {
  using namespace coef;
  const __m512 t = _mm512_abs_ps(x);
  const __m512 s = _mm512_mul_ps(x, x);
  __m512 p = _mm512_set1_ps(kErfSmall[5]);
  for (int i = 4; i >= 0; --i) p = _mm512_fmadd_ps(p, s, _mm512_set1_ps(kErfSmall[i]));
  const __m512 small = _mm512_fmadd_ps(p, x, x);
  const __mmask16 big = _mm512_cmp_ps_mask(t, _mm512_set1_ps(kErfSplit), _CMP_GT_OQ);
  if (!big) return small;
  const __m512 tt = _mm512_min_ps(t, _mm512_set1_ps(kErfMax));
  __m512 q = _mm512_set1_ps(kErfLarge[8]);
  for (int i = 7; i >= 0; --i) q = _mm512_fmadd_ps(q, tt, _mm512_set1_ps(kErfLarge[i]));
  q = _mm512_mul_ps(q, tt);
  __m512 large = _mm512_sub_ps(_mm512_set1_ps(1.0f), exp16(q));
  // copy the sign of x
  large = _mm512_castsi512_ps(_mm512_or_si512(
      _mm512_castps_si512(large),
      _mm512_and_si512(_mm512_castps_si512(x), _mm512_set1_epi32(static_cast<int>(0x80000000u)))));
  return _mm512_mask_blend_ps(big, small, large);
}

inline __m512 tanh16(__m512 x) {
  using namespace coef;
  const __m512 t = _mm512_abs_ps(x);
  const __m512 s = _mm512_mul_ps(x, x);
  __m512 p = _mm512_set1_ps(kTanh[4]);
  for (int i = 3; i >= 0; --i) p = _mm512_fmadd_ps(p, s, _mm512_set1_ps(kTanh[i]));
  // The sign of x is or-ed in so that tanh(−0) = −0 (x + x·(−0) rounds to +0).
  const __m512i sgn =
      _mm512_and_si512(_mm512_castps_si512(x), _mm512_set1_epi32(static_cast<int>(0x80000000u)));
  const __m512 small = _mm512_castsi512_ps(
      _mm512_or_si512(_mm512_castps_si512(_mm512_fmadd_ps(_mm512_mul_ps(p, s), x, x)), sgn));
  const __mmask16 big = _mm512_cmp_ps_mask(t, _mm512_set1_ps(kTanhSplit), _CMP_GT_OQ);
  if (!big) return small;
  const __m512 one = _mm512_set1_ps(1.0f);
  const __m512 e = exp16(_mm512_add_ps(t, t));
  __m512 large = _mm512_sub_ps(one, _mm512_div_ps(_mm512_set1_ps(2.0f), _mm512_add_ps(e, one)));
  large = _mm512_castsi512_ps(_mm512_or_si512(_mm512_castps_si512(large), sgn));
  return _mm512_mask_blend_ps(big, small, large);
}

inline __m512 sigmoid16(__m512 x) {
  const __m512 one = _mm512_set1_ps(1.0f);
  return _mm512_div_ps(one, _mm512_add_ps(one, exp16(_mm512_sub_ps(_mm512_setzero_ps(), x))));
}

inline __m512 silu16(__m512 x) {
  const __m512 one = _mm512_set1_ps(1.0f);
  return _mm512_div_ps(x, _mm512_add_ps(one, exp16(_mm512_sub_ps(_mm512_setzero_ps(), x))));
}

inline __m512 gelu16(__m512 x) {
  const __m512 e = erf16(_mm512_mul_ps(x, _mm512_set1_ps(coef::kInvSqrt2)));
  return _mm512_mul_ps(_mm512_mul_ps(x, _mm512_set1_ps(0.5f)), _mm512_add_ps(_mm512_set1_ps(1.0f), e));
}

inline __m512 relu16(__m512 x) {
  return _mm512_max_ps(_mm512_setzero_ps(), x);
}  // NaN stays NaN

// y[i] = f(x[i]) for i < n, 16 at a time, the tail with a masked load/store (y may == x).
template <class F>
inline void map16(const float* x, float* y, int64_t n, F f) {
  int64_t i = 0;
  for (; i + 16 <= n; i += 16) _mm512_storeu_ps(y + i, f(_mm512_loadu_ps(x + i)));
  if (i < n) {
    const __mmask16 m = static_cast<__mmask16>((1u << (n - i)) - 1);
    _mm512_mask_storeu_ps(y + i, m, f(_mm512_maskz_loadu_ps(m, x + i)));
  }
}
#endif  // SURE_X86_AVX512

#if defined(__AVX2__) && defined(__FMA__)

inline __m256 exp8(__m256 x) {
  using namespace coef;
  x = _mm256_min_ps(_mm256_set1_ps(kExpHi), _mm256_max_ps(_mm256_set1_ps(kExpLo), x));
  const __m256 n = _mm256_round_ps(_mm256_mul_ps(x, _mm256_set1_ps(kLog2e)),
                                   _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC);
  __m256 r = _mm256_fnmadd_ps(n, _mm256_set1_ps(kLn2Hi), x);
  r = _mm256_fnmadd_ps(n, _mm256_set1_ps(kLn2Lo), r);
  __m256 p = _mm256_set1_ps(kExp[4]);
  p = _mm256_fmadd_ps(p, r, _mm256_set1_ps(kExp[3]));
  p = _mm256_fmadd_ps(p, r, _mm256_set1_ps(kExp[2]));
  p = _mm256_fmadd_ps(p, r, _mm256_set1_ps(kExp[1]));
  p = _mm256_fmadd_ps(p, r, _mm256_set1_ps(kExp[0]));
  const __m256 r2 = _mm256_mul_ps(r, r);
  const __m256 e = _mm256_add_ps(_mm256_fmadd_ps(p, r2, r), _mm256_set1_ps(1.0f));
  // 2^n as 2^(n>>1)·2^(n−(n>>1)): both factors are normal for n in [-150, 129], and the second product rounds
  // once, so overflow to inf and subnormal results come out as with a single scaling (same as scalef).
  const __m256i ni = _mm256_cvtps_epi32(n);
  const __m256i n1 = _mm256_srai_epi32(ni, 1);
  const __m256i n2 = _mm256_sub_epi32(ni, n1);
  const __m256i bias = _mm256_set1_epi32(127);
  const __m256 s1 = _mm256_castsi256_ps(_mm256_slli_epi32(_mm256_add_epi32(n1, bias), 23));
  const __m256 s2 = _mm256_castsi256_ps(_mm256_slli_epi32(_mm256_add_epi32(n2, bias), 23));
  return _mm256_mul_ps(_mm256_mul_ps(e, s1), s2);
}

// 2^n·e for integral n in [-151, 129], one rounding (see exp8).
inline __m256 scale_pow2_8(__m256 e, __m256 n) {
  const __m256i ni = _mm256_cvtps_epi32(n);
  const __m256i n1 = _mm256_srai_epi32(ni, 1);
  const __m256i n2 = _mm256_sub_epi32(ni, n1);
  const __m256i bias = _mm256_set1_epi32(127);
  const __m256 s1 = _mm256_castsi256_ps(_mm256_slli_epi32(_mm256_add_epi32(n1, bias), 23));
  const __m256 s2 = _mm256_castsi256_ps(_mm256_slli_epi32(_mm256_add_epi32(n2, bias), 23));
  return _mm256_mul_ps(_mm256_mul_ps(e, s1), s2);
}

inline __m256 exp2_8(__m256 x) {
  using namespace coef;
  x = _mm256_min_ps(_mm256_set1_ps(kExp2Hi), _mm256_max_ps(_mm256_set1_ps(kExp2Lo), x));
  const __m256 n = _mm256_round_ps(x, _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC);
  const __m256 f = _mm256_sub_ps(x, n);
  __m256 p = _mm256_set1_ps(kExp2[5]);
  for (int i = 4; i >= 0; --i) p = _mm256_fmadd_ps(p, f, _mm256_set1_ps(kExp2[i]));
  return scale_pow2_8(_mm256_fmadd_ps(p, f, _mm256_set1_ps(1.0f)), n);
}

inline __m256 erf8(__m256 x) {
  using namespace coef;
  const __m256 sign = _mm256_castsi256_ps(_mm256_set1_epi32(static_cast<int>(0x80000000u)));
  const __m256 t = _mm256_andnot_ps(sign, x);
  const __m256 s = _mm256_mul_ps(x, x);
  __m256 p = _mm256_set1_ps(kErfSmall[5]);
  for (int i = 4; i >= 0; --i) p = _mm256_fmadd_ps(p, s, _mm256_set1_ps(kErfSmall[i]));
  const __m256 small = _mm256_fmadd_ps(p, x, x);
  const __m256 big = _mm256_cmp_ps(t, _mm256_set1_ps(kErfSplit), _CMP_GT_OQ);
  if (_mm256_testz_ps(big, big)) return small;
  const __m256 tt = _mm256_min_ps(t, _mm256_set1_ps(kErfMax));
  __m256 q = _mm256_set1_ps(kErfLarge[8]);
  for (int i = 7; i >= 0; --i) q = _mm256_fmadd_ps(q, tt, _mm256_set1_ps(kErfLarge[i]));
  q = _mm256_mul_ps(q, tt);
  __m256 large = _mm256_sub_ps(_mm256_set1_ps(1.0f), exp8(q));
  large = _mm256_or_ps(large, _mm256_and_ps(x, sign));
  return _mm256_blendv_ps(small, large, big);
}

inline __m256 tanh8(__m256 x) {
  using namespace coef;
  const __m256 sign = _mm256_castsi256_ps(_mm256_set1_epi32(static_cast<int>(0x80000000u)));
  const __m256 t = _mm256_andnot_ps(sign, x);
  const __m256 s = _mm256_mul_ps(x, x);
  __m256 p = _mm256_set1_ps(kTanh[4]);
  for (int i = 3; i >= 0; --i) p = _mm256_fmadd_ps(p, s, _mm256_set1_ps(kTanh[i]));
  const __m256 small = _mm256_or_ps(_mm256_fmadd_ps(_mm256_mul_ps(p, s), x, x), _mm256_and_ps(x, sign));
  const __m256 big = _mm256_cmp_ps(t, _mm256_set1_ps(kTanhSplit), _CMP_GT_OQ);
  if (_mm256_testz_ps(big, big)) return small;
  const __m256 one = _mm256_set1_ps(1.0f);
  const __m256 e = exp8(_mm256_add_ps(t, t));
  __m256 large = _mm256_sub_ps(one, _mm256_div_ps(_mm256_set1_ps(2.0f), _mm256_add_ps(e, one)));
  large = _mm256_or_ps(large, _mm256_and_ps(x, sign));
  return _mm256_blendv_ps(small, large, big);
}

inline __m256 sigmoid8(__m256 x) {
  const __m256 one = _mm256_set1_ps(1.0f);
  return _mm256_div_ps(one, _mm256_add_ps(one, exp8(_mm256_sub_ps(_mm256_setzero_ps(), x))));
}

inline __m256 silu8(__m256 x) {
  const __m256 one = _mm256_set1_ps(1.0f);
  return _mm256_div_ps(x, _mm256_add_ps(one, exp8(_mm256_sub_ps(_mm256_setzero_ps(), x))));
}

inline __m256 gelu8(__m256 x) {
  const __m256 e = erf8(_mm256_mul_ps(x, _mm256_set1_ps(coef::kInvSqrt2)));
  return _mm256_mul_ps(_mm256_mul_ps(x, _mm256_set1_ps(0.5f)), _mm256_add_ps(_mm256_set1_ps(1.0f), e));
}

inline __m256 relu8(__m256 x) {
  return _mm256_max_ps(_mm256_setzero_ps(), x);
}

// y[i] = f(x[i]) for i < n, 8 at a time, the tail through a zero-padded buffer (y may == x).
template <class F>
inline void map8(const float* x, float* y, int64_t n, F f) {
  int64_t i = 0;
  for (; i + 8 <= n; i += 8) _mm256_storeu_ps(y + i, f(_mm256_loadu_ps(x + i)));
  if (i < n) {
    alignas(32) float buf[8] = {};
    for (int64_t j = i; j < n; ++j) buf[j - i] = x[j];
    _mm256_store_ps(buf, f(_mm256_load_ps(buf)));
    for (int64_t j = i; j < n; ++j) y[j] = buf[j - i];
  }
}
#endif  // __AVX2__ && __FMA__

#if defined(__ARM_NEON) && defined(__aarch64__)
// The 4-wide NEON forms (float32x4_t): the AVX2 algorithms operation for operation (FMLA / FMLS fused like
// vfmadd / vfnmadd, FRINTN rounds ties to even like _MM_FROUND_TO_NEAREST_INT, FMAX / FMIN return NaN for a
// NaN input as the x86 operand order above does).

// 2^n·e for integral n in [-151, 129], one rounding (see exp8).
inline float32x4_t scale_pow2_4(float32x4_t e, float32x4_t n) {
  const int32x4_t ni = vcvtq_s32_f32(n);
  const int32x4_t n1 = vshrq_n_s32(ni, 1);
  const int32x4_t n2 = vsubq_s32(ni, n1);
  const int32x4_t bias = vdupq_n_s32(127);
  const float32x4_t s1 = vreinterpretq_f32_s32(vshlq_n_s32(vaddq_s32(n1, bias), 23));
  const float32x4_t s2 = vreinterpretq_f32_s32(vshlq_n_s32(vaddq_s32(n2, bias), 23));
  return vmulq_f32(vmulq_f32(e, s1), s2);
}

inline float32x4_t exp4(float32x4_t x) {
  using namespace coef;
  x = vminq_f32(vdupq_n_f32(kExpHi), vmaxq_f32(vdupq_n_f32(kExpLo), x));
  const float32x4_t n = vrndnq_f32(vmulq_f32(x, vdupq_n_f32(kLog2e)));
  float32x4_t r = vfmsq_f32(x, n, vdupq_n_f32(kLn2Hi));
  r = vfmsq_f32(r, n, vdupq_n_f32(kLn2Lo));
  float32x4_t p = vdupq_n_f32(kExp[4]);
  p = vfmaq_f32(vdupq_n_f32(kExp[3]), p, r);
  p = vfmaq_f32(vdupq_n_f32(kExp[2]), p, r);
  p = vfmaq_f32(vdupq_n_f32(kExp[1]), p, r);
  p = vfmaq_f32(vdupq_n_f32(kExp[0]), p, r);
  const float32x4_t r2 = vmulq_f32(r, r);
  const float32x4_t e = vaddq_f32(vfmaq_f32(r, p, r2), vdupq_n_f32(1.0f));
  return scale_pow2_4(e, n);
}

inline float32x4_t exp2_4(float32x4_t x) {
  using namespace coef;
  x = vminq_f32(vdupq_n_f32(kExp2Hi), vmaxq_f32(vdupq_n_f32(kExp2Lo), x));
  const float32x4_t n = vrndnq_f32(x);
  const float32x4_t f = vsubq_f32(x, n);
  float32x4_t p = vdupq_n_f32(kExp2[5]);
  for (int i = 4; i >= 0; --i) p = vfmaq_f32(vdupq_n_f32(kExp2[i]), p, f);
  return scale_pow2_4(vfmaq_f32(vdupq_n_f32(1.0f), p, f), n);
}

inline bool any4(uint32x4_t m) {
  return vmaxvq_u32(m) != 0;
}

inline float32x4_t erf4(float32x4_t x) {
  using namespace coef;
  const uint32x4_t sign = vdupq_n_u32(0x80000000u);
  const float32x4_t t = vabsq_f32(x);
  const float32x4_t s = vmulq_f32(x, x);
  float32x4_t p = vdupq_n_f32(kErfSmall[5]);
  for (int i = 4; i >= 0; --i) p = vfmaq_f32(vdupq_n_f32(kErfSmall[i]), p, s);
  const float32x4_t small = vfmaq_f32(x, p, x);
  const uint32x4_t big = vcgtq_f32(t, vdupq_n_f32(kErfSplit));
  if (!any4(big)) return small;
  const float32x4_t tt = vminq_f32(t, vdupq_n_f32(kErfMax));
  float32x4_t q = vdupq_n_f32(kErfLarge[8]);
  for (int i = 7; i >= 0; --i) q = vfmaq_f32(vdupq_n_f32(kErfLarge[i]), q, tt);
  q = vmulq_f32(q, tt);
  const float32x4_t large0 = vsubq_f32(vdupq_n_f32(1.0f), exp4(q));
  const float32x4_t large = vreinterpretq_f32_u32(
      vorrq_u32(vreinterpretq_u32_f32(large0), vandq_u32(vreinterpretq_u32_f32(x), sign)));
  return vbslq_f32(big, large, small);
}

inline float32x4_t tanh4(float32x4_t x) {
  using namespace coef;
  const uint32x4_t sgn = vandq_u32(vreinterpretq_u32_f32(x), vdupq_n_u32(0x80000000u));
  const float32x4_t t = vabsq_f32(x);
  const float32x4_t s = vmulq_f32(x, x);
  float32x4_t p = vdupq_n_f32(kTanh[4]);
  for (int i = 3; i >= 0; --i) p = vfmaq_f32(vdupq_n_f32(kTanh[i]), p, s);
  const float32x4_t small =
      vreinterpretq_f32_u32(vorrq_u32(vreinterpretq_u32_f32(vfmaq_f32(x, vmulq_f32(p, s), x)), sgn));
  const uint32x4_t big = vcgtq_f32(t, vdupq_n_f32(kTanhSplit));
  if (!any4(big)) return small;
  const float32x4_t one = vdupq_n_f32(1.0f);
  const float32x4_t e = exp4(vaddq_f32(t, t));
  const float32x4_t large0 = vsubq_f32(one, vdivq_f32(vdupq_n_f32(2.0f), vaddq_f32(e, one)));
  const float32x4_t large = vreinterpretq_f32_u32(vorrq_u32(vreinterpretq_u32_f32(large0), sgn));
  return vbslq_f32(big, large, small);
}

inline float32x4_t sigmoid4(float32x4_t x) {
  const float32x4_t one = vdupq_n_f32(1.0f);
  return vdivq_f32(one, vaddq_f32(one, exp4(vsubq_f32(vdupq_n_f32(0.0f), x))));
}

inline float32x4_t silu4(float32x4_t x) {
  const float32x4_t one = vdupq_n_f32(1.0f);
  return vdivq_f32(x, vaddq_f32(one, exp4(vsubq_f32(vdupq_n_f32(0.0f), x))));
}

inline float32x4_t gelu4(float32x4_t x) {
  const float32x4_t e = erf4(vmulq_f32(x, vdupq_n_f32(coef::kInvSqrt2)));
  return vmulq_f32(vmulq_f32(x, vdupq_n_f32(0.5f)), vaddq_f32(vdupq_n_f32(1.0f), e));
}

inline float32x4_t relu4(float32x4_t x) {
  return vmaxq_f32(vdupq_n_f32(0.0f), x);  // FMAX: NaN stays NaN
}

// y[i] = f(x[i]) for i < n, 4 at a time, the tail through a zero-padded buffer (y may == x).
template <class F>
inline void map4(const float* x, float* y, int64_t n, F f) {
  int64_t i = 0;
  for (; i + 4 <= n; i += 4) vst1q_f32(y + i, f(vld1q_f32(x + i)));
  if (i < n) {
    float buf[4] = {};
    for (int64_t j = i; j < n; ++j) buf[j - i] = x[j];
    vst1q_f32(buf, f(vld1q_f32(buf)));
    for (int64_t j = i; j < n; ++j) y[j] = buf[j - i];
  }
}
#endif  // __ARM_NEON && __aarch64__

}  // namespace SURE_VMATH_NS
}  // namespace sure::kernels::vmath
