// Opt-in wall-clock profile of the kernels by operator (`suremap bench model --profile`): calls, time and
// the FLOPs counted (kernels/flops.h) inside each operator. Off by default; then a kernel entry costs one
// relaxed atomic load. Only the outermost timed call in the process counts (a convolution's GEMMs, run on
// its worker threads, are part of the convolution), so the operators' times add up to the time spent in
// kernels. The FLOPs of a call are the process counter's increase during it. Meaningful when one stream at a
// time runs kernels (the benchmark); a second concurrent stream's calls are not timed.
#pragma once

#include <array>
#include <atomic>
#include <chrono>
#include <cstdint>

#include "kernels/flops.h"

namespace sure::kernels {

enum class Op : int { gemm, attention, conv, layernorm, rope, resize, kCount };
inline constexpr int kOps = static_cast<int>(Op::kCount);
const char* op_name(Op op);

struct OpTotals {
  uint64_t calls = 0, ns = 0, flops = 0;
};
using OpProfile = std::array<OpTotals, kOps>;

void set_profiling(bool on);
OpProfile profile_snapshot();  // totals since the start of the process
OpProfile profile_delta(const OpProfile& before, const OpProfile& after);

namespace detail {
inline std::atomic<bool>& profiling_flag() {
  static std::atomic<bool> on{false};
  return on;
}
inline std::atomic<bool>& profile_busy() {  // a timed call is running
  static std::atomic<bool> busy{false};
  return busy;
}
void profile_add(Op op, uint64_t ns, uint64_t flops);
}  // namespace detail

// Times the enclosing kernel call when profiling is on and no timed call is already running on this thread.
class ScopedOp {
 public:
  explicit ScopedOp(Op op) {
    if (!detail::profiling_flag().load(std::memory_order_relaxed)) return;
    bool idle = false;
    if (!detail::profile_busy().compare_exchange_strong(idle, true, std::memory_order_acquire)) return;
    op_ = op;
    active_ = true;
    flops0_ = flops_counted();
    t0_ = std::chrono::steady_clock::now();
  }
  ~ScopedOp() {
    if (!active_) return;
    const auto ns =
        std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now() - t0_);
    detail::profile_add(op_, static_cast<uint64_t>(ns.count()), flops_counted() - flops0_);
    detail::profile_busy().store(false, std::memory_order_release);
  }
  ScopedOp(const ScopedOp&) = delete;
  ScopedOp& operator=(const ScopedOp&) = delete;

 private:
  Op op_ = Op::gemm;
  bool active_ = false;
  uint64_t flops0_ = 0;
  std::chrono::steady_clock::time_point t0_;
};

}  // namespace sure::kernels
