#include "kernels/attention/attention_impl.h"

namespace sure::kernels::detail {

void attention_task__avx512bf16(const AttentionArgs& a, const int64_t* key_start, int head, int64_t q0,
                                int64_t q1) {
  using S = vmath::F32x16;
  if (a.head_dim == 64)
    vmath::flash_task<S, 64, vmath::FlashShapeBf16Dot<S, 64>>(a, key_start, head, q0, q1);
  else
    vmath::flash_task<S, 128, vmath::FlashShapeBf16Dot<S, 128>>(a, key_start, head, q0, q1);
}

}  // namespace sure::kernels::detail
