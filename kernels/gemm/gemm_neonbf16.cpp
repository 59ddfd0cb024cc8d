// FEAT_BF16 micro-kernel, 8 rows × 12 columns: BFDOT by element, the bf16 counterpart of vdpbf16ps. The
// packed layouts of gemm.h fit it as they are: one q-register of the weight panel holds 4 columns × one k
// pair, one q-register of the packed A holds 4 rows × one k pair, and
//   BFDOT acc.4s, b.8h, a.2h[r]:  acc[j] += b[j].k0·a[r].k0 + b[j].k1·a[r].k1
// so per k pair: 3 panel loads, 2 A loads, 24 BFDOT (48 multiply-adds per lane group), 24 accumulators.
// BFDOT has its own intermediate rounding and flushes denormals (FEAT_BF16 without EBF16), so its bits differ
// from the scalar variant's; the test holds it to the same error bound against the double reference.
#include <arm_neon.h>

#include "kernels/gemm/gemm_kernels.h"
#include "kernels/gemm/gemm_neon_tile.h"

namespace sure::kernels::gemm_detail {
namespace {

// Row r's pair is lane r % 4 of a0 (r < 4) or a1.
#define SURE_DOT(r)                                        \
  {                                                        \
    const bfloat16x8_t ar = (r) < 4 ? a0 : a1;             \
    c##r##0 = vbfdotq_laneq_f32(c##r##0, b0, ar, (r) % 4); \
    c##r##1 = vbfdotq_laneq_f32(c##r##1, b1, ar, (r) % 4); \
    c##r##2 = vbfdotq_laneq_f32(c##r##2, b2, ar, (r) % 4); \
  }

inline bfloat16x8_t load_bf16x8(const void* p) {
  return vreinterpretq_bf16_u16(vld1q_u16(static_cast<const uint16_t*>(p)));
}

}  // namespace

void bf16_gemm_8x12__neonbf16(int64_t kpairs, const uint32_t* a, const uint16_t* b, int64_t ldb, float* tile,
                              int64_t ldt, bool accumulate) {
  SURE_ROWS_8(SURE_ZERO)
#pragma GCC unroll 2
  for (int64_t q = 0; q < kpairs; ++q, a += 8, b += ldb) {
    const bfloat16x8_t a0 = load_bf16x8(a), a1 = load_bf16x8(a + 4);
    const bfloat16x8_t b0 = load_bf16x8(b), b1 = load_bf16x8(b + 8), b2 = load_bf16x8(b + 16);
    SURE_ROWS_8(SURE_DOT)
  }
  SURE_ROWS_8(SURE_STORE)
}

#undef SURE_ROWS_8
#undef SURE_ZERO
#undef SURE_STORE
#undef SURE_DOT

}  // namespace sure::kernels::gemm_detail
