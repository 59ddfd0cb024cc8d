// Sums of per-element terms over large pixel arrays, fast and still accurate: float sums over blocks of
// kBlock elements in kLanes independent lanes (the compiler vectorises them without reassociating), each
// block's lanes added to double totals. Used by the GN normal equations and the Huber scale fit.
#pragma once

#include <algorithm>
#include <cstddef>

namespace sure::core {

// add(i, acc, lane) adds element i's S terms into acc[j][lane]; totals[j] receives the S sums.
template <int S, class Add>
void LaneBlockSums(size_t n, Add&& add, double (&totals)[S]) {
  constexpr size_t kLanes = 8, kBlock = 128;
  float acc[S][kLanes];
  std::fill(totals, totals + S, 0.0);
  for (size_t i0 = 0; i0 < n; i0 += kBlock) {
    std::fill(&acc[0][0], &acc[0][0] + S * kLanes, 0.0f);
    const size_t i1 = std::min(n, i0 + kBlock);
    size_t i = i0;
    for (; i + kLanes <= i1; i += kLanes)
      for (size_t l = 0; l < kLanes; ++l) add(i + l, acc, l);
    for (; i < i1; ++i) add(i, acc, 0);
    for (int j = 0; j < S; ++j) {
      double block = 0.0;
      for (size_t l = 0; l < kLanes; ++l) block += acc[j][l];
      totals[j] += block;
    }
  }
}

}  // namespace sure::core
