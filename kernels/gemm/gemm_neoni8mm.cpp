// q8 micro-kernel with SMMLA (FEAT_I8MM), 4 rows × 16 columns, on the same packed A and B as the SDOT kernel.
// SMMLA multiplies a 2 × 8 int8 block (two rows, 8 k) by the transpose of another (two columns, 8 k) into a
// 2 × 2 int32 block: per pair of 4-k groups, 32-bit zips turn the A register pair into the row pairs (0, 1)
// and (2, 3) and each B register pair into two column pairs; 16 SMMLA per 8 k (twice SDOT's products per
// instruction). Per block the 2 × 2 results are unzipped to rows (64-bit zips) and scaled as in the
// reference (multiply and add, no FMA).
#include <arm_neon.h>

#include "kernels/gemm/gemm_kernels.h"

namespace sure::kernels::gemm_detail {

void q8_gemm_4x16__neoni8mm(int64_t kblocks, const int8_t* a, const int8_t* b, int64_t ldb, float* tile,
                            int64_t ldt, bool accumulate) {
  float32x4_t acc[4][4];
  for (auto& row : acc)
    for (auto& v : row) v = vdupq_n_f32(0.f);
  for (int64_t kb = 0; kb < kblocks; ++kb, a += 36 * 4, b += 36 * ldb) {
    // m[p][c]: rows (2p, 2p+1) × columns (2c, 2c+1) as [r0c0, r0c1, r1c0, r1c1].
    int32x4_t m[2][8];
    for (auto& row : m)
      for (auto& v : row) v = vdupq_n_s32(0);
#pragma GCC unroll 4
    for (int g = 0; g < kQ8Block / 4; g += 2) {
      const int32x4_t a0 = vreinterpretq_s32_s8(vld1q_s8(a + 16 * g));
      const int32x4_t a1 = vreinterpretq_s32_s8(vld1q_s8(a + 16 * (g + 1)));
      const int8x16_t rows[2] = {vreinterpretq_s8_s32(vzip1q_s32(a0, a1)),
                                 vreinterpretq_s8_s32(vzip2q_s32(a0, a1))};
      const int8_t* b0 = b + 4 * g * ldb;
      const int8_t* b1 = b0 + 4 * ldb;
      for (int q = 0; q < 4; ++q) {  // columns 4q .. 4q+3
        const int32x4_t x = vreinterpretq_s32_s8(vld1q_s8(b0 + 16 * q));
        const int32x4_t y = vreinterpretq_s32_s8(vld1q_s8(b1 + 16 * q));
        const int8x16_t lo = vreinterpretq_s8_s32(vzip1q_s32(x, y)),
                        hi = vreinterpretq_s8_s32(vzip2q_s32(x, y));
        for (int p = 0; p < 2; ++p) {
          m[p][2 * q] = vmmlaq_s32(m[p][2 * q], rows[p], lo);
          m[p][2 * q + 1] = vmmlaq_s32(m[p][2 * q + 1], rows[p], hi);
        }
      }
    }
    const float* sa = reinterpret_cast<const float*>(a + kQ8Block * 4);
    const float* sb = reinterpret_cast<const float*>(b + kQ8Block * ldb);
    for (int p = 0; p < 2; ++p)
      for (int h = 0; h < 4; ++h) {  // columns 4h .. 4h+3: pairs 2h and 2h+1
        const int64x2_t u = vreinterpretq_s64_s32(m[p][2 * h]), v = vreinterpretq_s64_s32(m[p][2 * h + 1]);
        const int32x4_t d[2] = {vreinterpretq_s32_s64(vzip1q_s64(u, v)),
                                vreinterpretq_s32_s64(vzip2q_s64(u, v))};
        const float32x4_t sbh = vld1q_f32(sb + 4 * h);
        for (int i = 0; i < 2; ++i) {
          const int r = 2 * p + i;
          const float32x4_t s = vmulq_f32(vdupq_n_f32(sa[r]), sbh);
          acc[r][h] = vaddq_f32(acc[r][h], vmulq_f32(vcvtq_f32_s32(d[i]), s));
        }
      }
  }
  for (int r = 0; r < 4; ++r)
    for (int h = 0; h < 4; ++h) {
      float* t = tile + r * ldt + 4 * h;
      vst1q_f32(t, accumulate ? vaddq_f32(vld1q_f32(t), acc[r][h]) : acc[r][h]);
    }
}

}  // namespace sure::kernels::gemm_detail
