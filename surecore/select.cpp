#include "surecore/select.h"

#include <algorithm>
#include <cmath>
#include <cstring>

namespace sure::core {

namespace {

// Monotonic map float → uint32: negative floats flipped, non-negative ones offset above them.
inline uint32_t Key(float f) {
  uint32_t u;
  std::memcpy(&u, &f, sizeof u);
  return (u & 0x80000000u) ? ~u : (u | 0x80000000u);
}
inline float Unkey(uint32_t k) {
  const uint32_t u = (k & 0x80000000u) ? (k & 0x7fffffffu) : ~k;
  float f;
  std::memcpy(&f, &u, sizeof f);
  return f;
}

// Finds the bucket holding rank k of a histogram; k becomes the rank inside it, *below the count before it.
uint32_t PickBucket(const uint32_t* hist, size_t* k, size_t* below) {
  uint32_t b = 0;
  while (*k >= hist[b]) *k -= hist[b], *below += hist[b], ++b;
  return b;
}

}  // namespace

std::pair<float, float> KthAndNextSmallest(const float* v, size_t n, size_t k,
                                           std::vector<uint32_t>* scratch) {
  scratch->assign(size_t{2} << 16, 0u);  // two histograms of 2^16 bins: the high and the low half of the key
  uint32_t* const high = scratch->data();
  uint32_t* const low = high + (size_t{1} << 16);
  for (size_t i = 0; i < n; ++i) ++high[Key(v[i]) >> 16];
  size_t rank = k, below = 0;
  const uint32_t b1 = PickBucket(high, &rank, &below);
  for (size_t i = 0; i < n; ++i) {
    const uint32_t key = Key(v[i]);
    if ((key >> 16) == b1) ++low[key & 0xffffu];
  }
  const uint32_t b2 = PickBucket(low, &rank, &below);
  const uint32_t kth = (b1 << 16) | b2;
  if (k + 1 >= n || below + low[b2] > k + 1) return {Unkey(kth), Unkey(kth)};  // k+1 shares the value
  uint32_t next = ~0u;  // the smallest key above kth (exists: k + 1 < n and at most k + 1 keys are ≤ kth)
  for (size_t i = 0; i < n; ++i) {
    const uint32_t key = Key(v[i]);
    if (key > kth) next = std::min(next, key);
  }
  return {Unkey(kth), Unkey(next)};
}

float Median(const float* v, size_t n, std::vector<uint32_t>* scratch) {
  if (n == 0) return 0.0f;
  if (n % 2 == 1) return KthAndNextSmallest(v, n, n / 2, scratch).first;
  const auto [a, b] = KthAndNextSmallest(v, n, n / 2 - 1, scratch);
  return 0.5f * (b + a);
}

double Quantile(const float* v, size_t n, double q, std::vector<uint32_t>* scratch) {
  if (n == 0) return 0.0;
  const double pos = std::clamp(q, 0.0, 1.0) * static_cast<double>(n - 1);
  const size_t k = static_cast<size_t>(std::floor(pos));
  const auto [lo, hi] = KthAndNextSmallest(v, n, k, scratch);
  return lo + (pos - static_cast<double>(k)) * (static_cast<double>(hi) - lo);
}

}  // namespace sure::core
