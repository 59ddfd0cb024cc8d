// The q8 block: kQ8Block = 32 values along K with one fp32 scale, and its one quantiser. Header-only and
// dependency-free, so that the GEMM's packing (weights at load, activations per token), the .surew q8 dtype
// (runtime/format/dtype.h) and the tools that write it (weights_tools/) all quantise with this one
// definition; `static` so that the copies inlined into kernel files built with different ISA flags never
// merge.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>

namespace sure::kernels {

inline constexpr int kQ8Block = 32;  // q8: values per scale along K

// Round to nearest, ties to even, for |v| < 2^22: adding 1.5·2^23 leaves no fraction bits, so the float
// addition rounds (in the default rounding mode) and the subtraction is exact. The same value as
// std::nearbyint there, without its libm call in code built for baseline x86-64, so loops over it vectorise.
static inline float round_even(float v) {
  return (v + 12582912.f) - 12582912.f;
}

// n values of x to q[0..n) = round-to-nearest-even(x / s) with s = max|x| / 127 (s = 0 and q = 0 when all
// are zero); returns s. Every q is in [-127, 127]. (The KV cache's q8 rows: one scale per token and head.)
static inline float quantize_q8(const float* x, int n, int8_t* q) {
  float amax = 0.f;
  for (int i = 0; i < n; ++i) amax = std::max(amax, std::fabs(x[i]));
  const float s = amax / 127.f, inv = amax > 0.f ? 127.f / amax : 0.f;
  for (int i = 0; i < n; ++i) q[i] = int8_t(std::clamp(round_even(x[i] * inv), -127.f, 127.f));
  return s;
}

// One block: n <= 32 values of x quantised as above, the rest of q[0..32) zero; returns s.
static inline float quantize_q8_block(const float* x, int n, int8_t* q) {
  const float s = quantize_q8(x, n, q);
  for (int i = n; i < kQ8Block; ++i) q[i] = 0;
  return s;
}

}  // namespace sure::kernels
