// NEON fp32 micro-kernel, 8 rows × 12 columns (the BLIS armv8a shape, written for 32 v-registers):
// 24 accumulators (8 rows × 3 q-registers), 3 panel loads and 2 A loads per k, and each A value used as a
// lane operand of FMLA (by element), so no broadcasts: 24 FMLA per 5 q-register loads, 29 of the 32
// registers live. The panel is 48 wide (a multiple of both 12 and 16: a matrix packed for NEON stays readable
// by the scalar 16-wide kernel), so the driver runs the kernel on 4 slices of each panel.
#include <arm_neon.h>

#include "kernels/gemm/gemm_kernels.h"
#include "kernels/gemm/gemm_neon_tile.h"

namespace sure::kernels::gemm_detail {
namespace {

// Row r's A value is lane r % 4 of a0 (r < 4) or a1.
#define SURE_FMA(r)                                      \
  {                                                      \
    const float32x4_t ar = (r) < 4 ? a0 : a1;            \
    c##r##0 = vfmaq_laneq_f32(c##r##0, b0, ar, (r) % 4); \
    c##r##1 = vfmaq_laneq_f32(c##r##1, b1, ar, (r) % 4); \
    c##r##2 = vfmaq_laneq_f32(c##r##2, b2, ar, (r) % 4); \
  }

}  // namespace

void f32_gemm_8x12__neon(int64_t k, const float* a, const float* b, int64_t ldb, float* tile, int64_t ldt,
                         bool accumulate) {
  SURE_ROWS_8(SURE_ZERO)
#pragma GCC unroll 2
  for (int64_t p = 0; p < k; ++p, a += 8, b += ldb) {
    const float32x4_t a0 = vld1q_f32(a), a1 = vld1q_f32(a + 4);
    const float32x4_t b0 = vld1q_f32(b), b1 = vld1q_f32(b + 4), b2 = vld1q_f32(b + 8);
    SURE_ROWS_8(SURE_FMA)
  }
  SURE_ROWS_8(SURE_STORE)
}

#undef SURE_ROWS_8
#undef SURE_ZERO
#undef SURE_STORE
#undef SURE_FMA

}  // namespace sure::kernels::gemm_detail
