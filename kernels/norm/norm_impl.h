// The one norm algorithm, templated on the vector wrapper of kernels/math/simd.h (S = F32x16 or F32x8).
// Included only by norm_avx2.cpp / norm_avx512.cpp.
#pragma once

#include <cmath>
#include <cstdint>
#include <limits>

#include "kernels/math/simd.h"

namespace sure::kernels::vmath {
inline namespace SURE_VMATH_NS {

// Two-pass LayerNorm of one row; two accumulators per pass, fixed order.
template <class S>
void layernorm_row(const float* x, int64_t d, const float* g, const float* b, float eps, float* y) {
  using V = typename S::V;
  constexpr int W = S::W;
  V s0 = S::zero(), s1 = S::zero();
  int64_t i = 0;
  for (; i + 2 * W <= d; i += 2 * W) {
    s0 = S::add(s0, S::load(x + i));
    s1 = S::add(s1, S::load(x + i + W));
  }
  for (; i + W <= d; i += W) s0 = S::add(s0, S::load(x + i));
  if (i < d) s1 = S::add(s1, S::loadn(x + i, d - i));
  const float mean = S::reduce_add(S::add(s0, s1)) / static_cast<float>(d);
  const V m = S::set1(mean);
  s0 = S::zero();
  s1 = S::zero();
  for (i = 0; i + 2 * W <= d; i += 2 * W) {
    const V a = S::sub(S::load(x + i), m), c = S::sub(S::load(x + i + W), m);
    s0 = S::fma(a, a, s0);
    s1 = S::fma(c, c, s1);
  }
  for (; i + W <= d; i += W) {
    const V a = S::sub(S::load(x + i), m);
    s0 = S::fma(a, a, s0);
  }
  if (i < d) {
    const V a = S::keepn(S::sub(S::loadn(x + i, d - i), m), d - i);
    s1 = S::fma(a, a, s1);
  }
  const float var = S::reduce_add(S::add(s0, s1)) / static_cast<float>(d);
  const V r = S::set1(1.0f / std::sqrt(var + eps));
  auto one = [&](V v, int64_t at, int64_t n) {
    V z = S::mul(S::sub(v, m), r);
    if (g) z = S::mul(z, n == W ? S::load(g + at) : S::loadn(g + at, n));
    if (b) z = S::add(z, n == W ? S::load(b + at) : S::loadn(b + at, n));
    return z;
  };
  for (i = 0; i + W <= d; i += W) S::store(y + i, one(S::load(x + i), i, W));
  if (i < d) S::storen(y + i, one(S::loadn(x + i, d - i), i, d - i), d - i);
}

// Softmax of one row in place: max, then exp(x − max) stored and summed, then scaled by 1/sum.
template <class S>
void softmax_row(float* x, int64_t n) {
  using V = typename S::V;
  constexpr int W = S::W;
  const float ninf = -std::numeric_limits<float>::infinity();
  V mx = S::set1(ninf);
  int64_t i = 0;
  for (; i + W <= n; i += W) mx = S::max(mx, S::load(x + i));
  if (i < n) mx = S::max(mx, S::loadn_fill(x + i, n - i, ninf));
  const float m = S::reduce_max(mx);
  if (m == ninf) {
    for (i = 0; i < n; ++i) x[i] = 0.0f;
    return;
  }
  const V mv = S::set1(m);
  V s0 = S::zero(), s1 = S::zero();
  for (i = 0; i + 2 * W <= n; i += 2 * W) {
    const V e0 = S::exp(S::sub(S::load(x + i), mv)), e1 = S::exp(S::sub(S::load(x + i + W), mv));
    S::store(x + i, e0);
    S::store(x + i + W, e1);
    s0 = S::add(s0, e0);
    s1 = S::add(s1, e1);
  }
  for (; i + W <= n; i += W) {
    const V e0 = S::exp(S::sub(S::load(x + i), mv));
    S::store(x + i, e0);
    s0 = S::add(s0, e0);
  }
  if (i < n) {
    const V e1 = S::exp(S::sub(S::loadn_fill(x + i, n - i, ninf), mv));  // fill lanes give exp(−inf) = 0
    S::storen(x + i, e1, n - i);
    s1 = S::add(s1, e1);
  }
  const V inv = S::set1(1.0f / S::reduce_add(S::add(s0, s1)));
  for (i = 0; i + W <= n; i += W) S::store(x + i, S::mul(S::load(x + i), inv));
  if (i < n) S::storen(x + i, S::mul(S::loadn(x + i, n - i), inv), n - i);
}

}  // namespace SURE_VMATH_NS
}  // namespace sure::kernels::vmath
