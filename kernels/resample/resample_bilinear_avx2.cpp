// AVX2 bilinear row micro-kernel: 8 channels per step, masked tail; mul/add only (no FMA) to stay
// bit-identical with the scalar reference.
#include <immintrin.h>

#include "kernels/resample/resample_kernels.h"

namespace sure::kernels::detail {
namespace {

inline __m256 lerp8(__m256 a0, __m256 a1, __m256 b0, __m256 b1, __m256 m0, __m256 m1, __m256 l0, __m256 l1) {
  const __m256 top = _mm256_add_ps(_mm256_mul_ps(a0, m0), _mm256_mul_ps(a1, m1));
  const __m256 bot = _mm256_add_ps(_mm256_mul_ps(b0, m0), _mm256_mul_ps(b1, m1));
  return _mm256_add_ps(_mm256_mul_ps(top, l0), _mm256_mul_ps(bot, l1));
}

}  // namespace

void f32_bilinear_row__avx2(const BilinearRow& r) {
  const __m256 l0 = _mm256_set1_ps(r.l0), l1 = _mm256_set1_ps(r.l1);
  const int c = r.c;
  const int tail = c % 8;
  alignas(32) int32_t mask_bits[8];
  for (int i = 0; i < 8; ++i) mask_bits[i] = i < tail ? -1 : 0;
  const __m256i mask = _mm256_load_si256(reinterpret_cast<const __m256i*>(mask_bits));
  for (int j = 0; j < r.ow; ++j) {
    const float* a0 = r.r0 + r.c0[j];
    const float* a1 = r.r0 + r.c1[j];
    const float* b0 = r.r1 + r.c0[j];
    const float* b1 = r.r1 + r.c1[j];
    const __m256 m0 = _mm256_set1_ps(r.m0[j]), m1 = _mm256_set1_ps(r.m1[j]);
    float* o = r.out + static_cast<int64_t>(j) * c;
    int ch = 0;
    for (; ch + 8 <= c; ch += 8) {
      _mm256_storeu_ps(o + ch, lerp8(_mm256_loadu_ps(a0 + ch), _mm256_loadu_ps(a1 + ch),
                                     _mm256_loadu_ps(b0 + ch), _mm256_loadu_ps(b1 + ch), m0, m1, l0, l1));
    }
    if (tail) {
      const __m256 v =
          lerp8(_mm256_maskload_ps(a0 + ch, mask), _mm256_maskload_ps(a1 + ch, mask),
                _mm256_maskload_ps(b0 + ch, mask), _mm256_maskload_ps(b1 + ch, mask), m0, m1, l0, l1);
      _mm256_maskstore_ps(o + ch, mask, v);
    }
  }
}

}  // namespace sure::kernels::detail
