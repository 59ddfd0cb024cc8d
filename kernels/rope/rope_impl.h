// The RoPE algorithms, templated on the vector wrapper of kernels/math/simd.h. Included by rope_avx2.cpp and
// rope_avx512.cpp only.
#pragma once

#include <cstdint>

#include "kernels/math/simd.h"

namespace sure::kernels::vmath {
inline namespace SURE_VMATH_NS {

template <class S>
void rope_rotate_half_2d_token(float* x, int heads, int head_dim, const float* cos, const float* sin) {
  using V = typename S::V;
  constexpr int W = S::W;
  const int64_t q = head_dim / 4;
  for (int h = 0; h < heads; ++h) {
    for (int half = 0; half < 2; ++half) {
      float* a = x + static_cast<int64_t>(h) * head_dim + half * 2 * q;
      float* b = a + q;
      const float* c = cos + half * q;
      const float* s = sin + half * q;
      for (int64_t j = 0; j < q; j += W) {
        const int64_t n = q - j < W ? q - j : W;
        const V va = n == W ? S::load(a + j) : S::loadn(a + j, n);
        const V vb = n == W ? S::load(b + j) : S::loadn(b + j, n);
        const V vc = n == W ? S::load(c + j) : S::loadn(c + j, n);
        const V vs = n == W ? S::load(s + j) : S::loadn(s + j, n);
        const V ra = S::fnma(vb, vs, S::mul(va, vc));
        const V rb = S::fma(va, vs, S::mul(vb, vc));
        if (n == W) {
          S::store(a + j, ra);
          S::store(b + j, rb);
        } else {
          S::storen(a + j, ra, n);
          S::storen(b + j, rb, n);
        }
      }
    }
  }
}

template <class S>
void rope_interleaved_token(float* x, int heads, int head_dim, const float* cos, const float* sin) {
  using V = typename S::V;
  constexpr int W = S::W;
  for (int h = 0; h < heads; ++h) {
    float* xh = x + static_cast<int64_t>(h) * head_dim;
    for (int64_t d = 0; d < head_dim; d += W) {
      const int64_t n = head_dim - d < W ? head_dim - d : W;  // even
      const V v = n == W ? S::load(xh + d) : S::loadn(xh + d, n);
      const V c = S::load_dup_pairs(cos + d / 2, n / 2);
      const V s = S::load_dup_pairs(sin + d / 2, n / 2);
      const V r = S::fmaddsub(v, c, S::mul(S::swap_pairs(v), s));
      if (n == W)
        S::store(xh + d, r);
      else
        S::storen(xh + d, r, n);
    }
  }
}

}  // namespace SURE_VMATH_NS
}  // namespace sure::kernels::vmath
