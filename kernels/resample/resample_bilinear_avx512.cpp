// AVX-512 bilinear row micro-kernel: 16 channels per step, masked tail; mul/add only (no FMA) to stay
// bit-identical with the scalar reference.
#include "kernels/math/x86_simd.h"
#include "kernels/resample/resample_kernels.h"

namespace sure::kernels::detail {
namespace {

inline __m512 lerp16(__m512 a0, __m512 a1, __m512 b0, __m512 b1, __m512 m0, __m512 m1, __m512 l0, __m512 l1) {
  const __m512 top = _mm512_add_ps(_mm512_mul_ps(a0, m0), _mm512_mul_ps(a1, m1));
  const __m512 bot = _mm512_add_ps(_mm512_mul_ps(b0, m0), _mm512_mul_ps(b1, m1));
  return _mm512_add_ps(_mm512_mul_ps(top, l0), _mm512_mul_ps(bot, l1));
}

}  // namespace

void f32_bilinear_row__avx512(const BilinearRow& r) {
  const __m512 l0 = _mm512_set1_ps(r.l0), l1 = _mm512_set1_ps(r.l1);
  const int c = r.c;
  const __mmask16 tail = static_cast<__mmask16>((1u << (c % 16)) - 1u);
  for (int j = 0; j < r.ow; ++j) {
    const float* a0 = r.r0 + r.c0[j];
    const float* a1 = r.r0 + r.c1[j];
    const float* b0 = r.r1 + r.c0[j];
    const float* b1 = r.r1 + r.c1[j];
    const __m512 m0 = _mm512_set1_ps(r.m0[j]), m1 = _mm512_set1_ps(r.m1[j]);
    float* o = r.out + static_cast<int64_t>(j) * c;
    int ch = 0;
    for (; ch + 16 <= c; ch += 16) {
      _mm512_storeu_ps(o + ch, lerp16(_mm512_loadu_ps(a0 + ch), _mm512_loadu_ps(a1 + ch),
                                      _mm512_loadu_ps(b0 + ch), _mm512_loadu_ps(b1 + ch), m0, m1, l0, l1));
    }
    if (tail) {
      const __m512 v =
          lerp16(_mm512_maskz_loadu_ps(tail, a0 + ch), _mm512_maskz_loadu_ps(tail, a1 + ch),
                 _mm512_maskz_loadu_ps(tail, b0 + ch), _mm512_maskz_loadu_ps(tail, b1 + ch), m0, m1, l0, l1);
      _mm512_mask_storeu_ps(o + ch, tail, v);
    }
  }
}

}  // namespace sure::kernels::detail
