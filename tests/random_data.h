// Seeded random test data (std::mt19937), one definition for every suite.
#pragma once

#include <cstddef>
#include <cstdint>
#include <random>
#include <vector>

namespace sure::test {

// n draws of U[lo, hi) from rng.
template <class T, class Rng>
std::vector<T> uniform_values(size_t n, Rng& rng, T lo = T(-1), T hi = T(1)) {
  std::uniform_real_distribution<T> d(lo, hi);
  std::vector<T> v(n);
  for (auto& x : v) x = d(rng);
  return v;
}

// n floats U[lo, hi) from a fresh generator seeded with `seed`.
inline std::vector<float> uniform_floats(size_t n, uint32_t seed, float lo = -1.0f, float hi = 1.0f) {
  std::mt19937 rng(seed);
  return uniform_values<float>(n, rng, lo, hi);
}

// n floats N(0, scale²) from rng.
template <class Rng>
std::vector<float> normal_floats(size_t n, Rng& rng, float scale = 1.f) {
  std::normal_distribution<float> d(0.f, scale);
  std::vector<float> v(n);
  for (auto& x : v) x = d(rng);
  return v;
}

}  // namespace sure::test
