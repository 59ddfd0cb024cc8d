// Radix selection (select.h) against std::nth_element / sorting on random arrays with duplicates, negative
// values, zeros of both signs and infinities, at every rank of small arrays and sampled ranks of large ones.
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>

#include "surecore/select.h"

using namespace sure::core;

namespace {

std::vector<float> random_values(size_t n, int kind, std::mt19937& rng) {
  std::vector<float> v(n);
  std::lognormal_distribution<float> logn(0.f, 2.f);
  std::uniform_int_distribution<int> small(-3, 3);
  std::normal_distribution<float> normal(0.f, 1.f);
  for (float& x : v) {
    if (kind == 0) x = logn(rng);                       // positive, wide range (variances, distances)
    if (kind == 1) x = static_cast<float>(small(rng));  // heavy duplicates, negatives, zero
    if (kind == 2) x = normal(rng) * 1e-3f;             // one narrow bucket
  }
  if (kind == 1 && n > 4)
    v[0] = -0.0f, v[1] = std::numeric_limits<float>::infinity(),
    v[2] = -std::numeric_limits<float>::infinity();
  return v;
}

// Equal values, or both NaN (interpolating between equal infinities gives NaN on both sides).
bool same(double x, double y) {
  return x == y || (std::isnan(x) && std::isnan(y));
}

}  // namespace

TEST_CASE("select: k-th and next smallest equal the sorted array at every rank") {
  std::mt19937 rng(7);
  std::vector<uint32_t> scratch;
  for (size_t n : {1u, 2u, 3u, 10u, 257u}) {
    for (int kind = 0; kind < 3; ++kind) {
      std::vector<float> v = random_values(n, kind, rng), sorted = v;
      std::sort(sorted.begin(), sorted.end());
      for (size_t k = 0; k < n; ++k) {
        const auto [a, b] = KthAndNextSmallest(v.data(), n, k, &scratch);
        CAPTURE(n);
        CAPTURE(kind);
        CAPTURE(k);
        CHECK(a == sorted[k]);
        CHECK(b == sorted[std::min(k + 1, n - 1)]);
      }
    }
  }
}

TEST_CASE("select: median and quantile on large arrays equal nth_element's") {
  std::mt19937 rng(11);
  std::vector<uint32_t> scratch;
  for (size_t n : {148519u, 148520u}) {
    for (int kind = 0; kind < 3; ++kind) {
      const std::vector<float> v = random_values(n, kind, rng);
      std::vector<float> w = v;
      const size_t k = (n - 1) / 2;  // lower middle
      std::nth_element(w.begin(), w.begin() + static_cast<long>(k), w.end());
      const float lo = w[k], hi = *std::min_element(w.begin() + static_cast<long>(k) + 1, w.end());
      const float expected = n % 2 ? lo : 0.5f * (hi + lo);
      CHECK(Median(v.data(), n, &scratch) == expected);
      for (double q : {0.0, 0.1, 0.7, 0.9, 1.0}) {
        w = v;
        const double pos = q * static_cast<double>(n - 1);
        const size_t kq = static_cast<size_t>(std::floor(pos));
        std::nth_element(w.begin(), w.begin() + static_cast<long>(kq), w.end());
        const double a = w[kq];
        const double b = kq + 1 < n ? *std::min_element(w.begin() + static_cast<long>(kq) + 1, w.end()) : a;
        CAPTURE(q);
        CHECK(same(Quantile(v.data(), n, q, &scratch), a + (pos - static_cast<double>(kq)) * (b - a)));
      }
    }
  }
  CHECK(Median(nullptr, 0, &scratch) == 0.0f);
  CHECK(Quantile(nullptr, 0, 0.5, &scratch) == 0.0);
}
