#include "kernels/attention/attention_impl.h"

namespace sure::kernels::detail {

void attention_task__avx2(const AttentionArgs& a, const int64_t* key_start, int head, int64_t q0,
                          int64_t q1) {
  vmath::flash_task_any_dim<vmath::F32x8>(a, key_start, head, q0, q1, "attention_task__avx2");
}

}  // namespace sure::kernels::detail
