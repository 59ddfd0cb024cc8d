// Process-wide count of the arithmetic the heavy kernels performed (GEMM: 2·m·n·k, including every
// convolution, which lowers to GEMM; attention: 4·nq·nk·head_dim per head, masked-out keys included).
// Elementwise kernels (norms, activations, RoPE, resizes) are not counted: they are O(tokens·dim), a small share of
// a LingBot-Map frame (`suremap bench model --profile` times every operator; docs/performance/). Benchmarks read the counter before and after a frame to report the FLOPs of every
// layer and the fraction of the machine's peak reached. One relaxed atomic add per kernel call.
#pragma once

#include <atomic>
#include <cstdint>

namespace sure::kernels {

inline std::atomic<uint64_t>& flop_counter() {
  static std::atomic<uint64_t> counter{0};
  return counter;
}
inline void count_flops(double flops) {
  flop_counter().fetch_add(static_cast<uint64_t>(flops), std::memory_order_relaxed);
}
inline uint64_t flops_counted() {
  return flop_counter().load(std::memory_order_relaxed);
}

}  // namespace sure::kernels
