// Exact order statistics of float arrays in linear time without reordering the input: radix selection on
// the order-preserving integer image of the floats: a histogram of the high 16 bits picks the bucket, a
// histogram of the low 16 bits of that bucket's members the value. Same values as std::nth_element, faster on
// the 10⁵–10⁷ pixel arrays (docs/results.md) of GN, filtering and the scale fit. NaNs sort after +inf.
#pragma once

#include <cstddef>
#include <cstdint>
#include <utility>
#include <vector>

namespace sure::core {

// The k-th and (k+1)-th smallest of v[0, n) (0-based; the second equals the first when k + 1 == n).
// Requires k < n. `scratch` is reused between calls.
std::pair<float, float> KthAndNextSmallest(const float* v, size_t n, size_t k,
                                           std::vector<uint32_t>* scratch);

// Median of v[0, n): the middle element, or the mean of the middle two for even n; 0 for n = 0.
float Median(const float* v, size_t n, std::vector<uint32_t>* scratch);

// Linear-interpolated quantile q ∈ [0, 1] (numpy's default): v_k + (pos − k)(v_{k+1} − v_k), pos = q (n − 1).
double Quantile(const float* v, size_t n, double q, std::vector<uint32_t>* scratch);

}  // namespace sure::core
