#include "kernels/profile/profile.h"

namespace sure::kernels {
namespace {

struct Counters {
  std::atomic<uint64_t> calls{0}, ns{0}, flops{0};
};
Counters g_counters[kOps];

}  // namespace

const char* op_name(Op op) {
  static const char* const kNames[kOps] = {"gemm", "attention", "conv", "layernorm", "rope", "resize"};
  const int i = static_cast<int>(op);
  return i >= 0 && i < kOps ? kNames[i] : "?";
}

void set_profiling(bool on) {
  detail::profiling_flag().store(on, std::memory_order_relaxed);
}

OpProfile profile_snapshot() {
  OpProfile p;
  for (int i = 0; i < kOps; ++i) {
    p[i].calls = g_counters[i].calls.load(std::memory_order_relaxed);
    p[i].ns = g_counters[i].ns.load(std::memory_order_relaxed);
    p[i].flops = g_counters[i].flops.load(std::memory_order_relaxed);
  }
  return p;
}

OpProfile profile_delta(const OpProfile& before, const OpProfile& after) {
  OpProfile d;
  for (int i = 0; i < kOps; ++i) {
    d[i].calls = after[i].calls - before[i].calls;
    d[i].ns = after[i].ns - before[i].ns;
    d[i].flops = after[i].flops - before[i].flops;
  }
  return d;
}

namespace detail {
void profile_add(Op op, uint64_t ns, uint64_t flops) {
  Counters& c = g_counters[static_cast<int>(op)];
  c.calls.fetch_add(1, std::memory_order_relaxed);
  c.ns.fetch_add(ns, std::memory_order_relaxed);
  c.flops.fetch_add(flops, std::memory_order_relaxed);
}
}  // namespace detail

}  // namespace sure::kernels
