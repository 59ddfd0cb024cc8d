#include "kernels/attention/attention.h"

#include <vector>

#include "kernels/attention/attention_kernels.h"
#include "kernels/cpu.h"
#include "kernels/parallel.h"

namespace sure::kernels {

void attention(const AttentionArgs& a, int threads) {
  if (a.nq <= 0 || a.heads <= 0) return;
  detail::AttentionTaskFn fn = nullptr;
  if (a.head_dim == 64 || a.head_dim == 128) {
    switch (active_isa()) {
#if defined(SURE_KERNELS_AVX512)
      case Isa::avx512:
        fn = detail::attention_task__avx512;
        break;
#endif
#if defined(SURE_KERNELS_AVX2)
      case Isa::avx2:
        fn = detail::attention_task__avx2;
        break;
#endif
      default:
        break;
    }
  }
  if (!fn) return attention_reference(a);
  std::vector<int64_t> key_start(a.nseg + 1, 0);
  for (int s = 0; s < a.nseg; ++s) key_start[s + 1] = key_start[s] + a.segments[s].tokens;
  const int64_t qblocks = (a.nq + detail::kQueriesPerTask - 1) / detail::kQueriesPerTask;
  parallel_for(a.heads * qblocks, threads, [&](int64_t task) {
    const int h = static_cast<int>(task / qblocks);
    const int64_t q0 = (task % qblocks) * detail::kQueriesPerTask;
    const int64_t q1 = q0 + detail::kQueriesPerTask < a.nq ? q0 + detail::kQueriesPerTask : a.nq;
    fn(a, key_start.data(), h, q0, q1);
  });
}

}  // namespace sure::kernels
