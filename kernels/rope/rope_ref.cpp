// Scalar references: the formulas of rope.h, fp32, no fusion.
#include "kernels/rope/rope.h"
#include "kernels/rope/rope_kernels.h"

namespace sure::kernels {
namespace detail {

void rope_rotate_half_2d_token__ref(float* x, int heads, int head_dim, const float* cos, const float* sin) {
  const int q = head_dim / 4;
  for (int h = 0; h < heads; ++h)
    for (int half = 0; half < 2; ++half) {
      float* a = x + h * head_dim + half * 2 * q;
      float* b = a + q;
      for (int j = 0; j < q; ++j) {
        const float c = cos[half * q + j], s = sin[half * q + j];
        const float a0 = a[j], b0 = b[j];
        a[j] = a0 * c - b0 * s;
        b[j] = b0 * c + a0 * s;
      }
    }
}

void rope_interleaved_token__ref(float* x, int heads, int head_dim, const float* cos, const float* sin) {
  for (int h = 0; h < heads; ++h)
    for (int i = 0; i < head_dim / 2; ++i) {
      float* p = x + h * head_dim + 2 * i;
      const float x0 = p[0], x1 = p[1];
      p[0] = x0 * cos[i] - x1 * sin[i];
      p[1] = x1 * cos[i] + x0 * sin[i];
    }
}

}  // namespace detail

void rope_rotate_half_2d_reference(float* x, int64_t tokens, int heads, int head_dim, int64_t ld_token,
                                   const float* cos, const float* sin) {
  const int64_t half = head_dim / 2;
  for (int64_t t = 0; t < tokens; ++t)
    detail::rope_rotate_half_2d_token__ref(x + t * ld_token, heads, head_dim, cos + t * half, sin + t * half);
}

void rope_interleaved_reference(float* x, int64_t tokens, int heads, int head_dim, int64_t ld_token,
                                const float* cos, const float* sin) {
  const int64_t half = head_dim / 2;
  for (int64_t t = 0; t < tokens; ++t)
    detail::rope_interleaved_token__ref(x + t * ld_token, heads, head_dim, cos + t * half, sin + t * half);
}

}  // namespace sure::kernels
