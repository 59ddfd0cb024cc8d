// q8 micro-kernel with SDOT (FEAT_DotProd), 4 rows × 16 columns. One group of 4 k is one q-register of A
// (4 rows × 4 bytes) and four of B (16 columns × 4 bytes); SDOT by element multiplies a B register by the
// row's 4 bytes (lane r of A) and adds the 4-byte dots to 4 int32 lanes: 16 SDOT per group, 16 int32
// accumulators per block, its scales applied once per block (multiply and add, no FMA, as the scalar
// reference).
#include <arm_neon.h>

#include "kernels/gemm/gemm_kernels.h"

namespace sure::kernels::gemm_detail {

void q8_gemm_4x16__neondot(int64_t kblocks, const int8_t* a, const int8_t* b, int64_t ldb, float* tile,
                           int64_t ldt, bool accumulate) {
  float32x4_t acc[4][4];
  for (auto& row : acc)
    for (auto& v : row) v = vdupq_n_f32(0.f);
  for (int64_t kb = 0; kb < kblocks; ++kb, a += 36 * 4, b += 36 * ldb) {
    int32x4_t d[4][4];
    for (auto& row : d)
      for (auto& v : row) v = vdupq_n_s32(0);
#pragma GCC unroll 8
    for (int g = 0; g < kQ8Block / 4; ++g) {
      const int8x16_t av = vld1q_s8(a + 16 * g);
      const int8_t* bg = b + 4 * g * ldb;
      const int8x16_t b0 = vld1q_s8(bg), b1 = vld1q_s8(bg + 16), b2 = vld1q_s8(bg + 32),
                      b3 = vld1q_s8(bg + 48);
#define SURE_DOT(r)                              \
  d[r][0] = vdotq_laneq_s32(d[r][0], b0, av, r); \
  d[r][1] = vdotq_laneq_s32(d[r][1], b1, av, r); \
  d[r][2] = vdotq_laneq_s32(d[r][2], b2, av, r); \
  d[r][3] = vdotq_laneq_s32(d[r][3], b3, av, r);
      SURE_DOT(0) SURE_DOT(1) SURE_DOT(2) SURE_DOT(3)
#undef SURE_DOT
    }
    const float* sa = reinterpret_cast<const float*>(a + kQ8Block * 4);
    const float* sb = reinterpret_cast<const float*>(b + kQ8Block * ldb);
    for (int r = 0; r < 4; ++r)
      for (int h = 0; h < 4; ++h) {
        const float32x4_t s = vmulq_f32(vdupq_n_f32(sa[r]), vld1q_f32(sb + 4 * h));
        acc[r][h] = vaddq_f32(acc[r][h], vmulq_f32(vcvtq_f32_s32(d[r][h]), s));
      }
  }
  for (int r = 0; r < 4; ++r)
    for (int h = 0; h < 4; ++h) {
      float* t = tile + r * ldt + 4 * h;
      vst1q_f32(t, accumulate ? vaddq_f32(vld1q_f32(t), acc[r][h]) : acc[r][h]);
    }
}

}  // namespace sure::kernels::gemm_detail
