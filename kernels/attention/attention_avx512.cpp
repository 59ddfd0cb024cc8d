#include "kernels/attention/attention_impl.h"

namespace sure::kernels::detail {

void attention_task__avx512(const AttentionArgs& a, const int64_t* key_start, int head, int64_t q0,
                            int64_t q1) {
  if (a.head_dim == 64)
    vmath::flash_task<vmath::F32x16, 64>(a, key_start, head, q0, q1);
  else
    vmath::flash_task<vmath::F32x16, 128>(a, key_start, head, q0, q1);
}

}  // namespace sure::kernels::detail
