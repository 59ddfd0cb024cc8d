// Scalar micro-kernels (the Isa::scalar level): 4 × 16 tiles on any panel width that is a multiple of 16.
// (q8: the reference of the exact integer dot products.)
// Each element is one sequential multiply-add chain over k, so the tile shape does not change the bits.
#include "kernels/gemm/gemm_kernels.h"

namespace sure::kernels::gemm_detail {

void f32_gemm_4x16__scalar(int64_t k, const float* a, const float* b, int64_t ldb, float* tile, int64_t ldt,
                           bool accumulate) {
  float acc[4][16] = {};
  for (int64_t p = 0; p < k; ++p, a += 4, b += ldb)
    for (int r = 0; r < 4; ++r)
      for (int j = 0; j < 16; ++j) acc[r][j] += a[r] * b[j];
  for (int r = 0; r < 4; ++r)
    for (int j = 0; j < 16; ++j) tile[r * ldt + j] = accumulate ? tile[r * ldt + j] + acc[r][j] : acc[r][j];
}

static inline float lo_bf16(uint32_t v) {
  union {
    uint32_t u;
    float f;
  } x{v << 16};
  return x.f;
}
static inline float hi_bf16(uint32_t v) {
  union {
    uint32_t u;
    float f;
  } x{v & 0xffff0000u};
  return x.f;
}

void bf16_gemm_4x16__scalar(int64_t kpairs, const uint32_t* a, const uint16_t* b, int64_t ldb, float* tile,
                            int64_t ldt, bool accumulate) {
  float acc[4][16] = {};
  for (int64_t q = 0; q < kpairs; ++q, a += 4, b += ldb)
    for (int r = 0; r < 4; ++r) {
      const float a0 = lo_bf16(a[r]), a1 = hi_bf16(a[r]);
      for (int j = 0; j < 16; ++j) {
        acc[r][j] += a0 * lo_bf16(b[2 * j]);
        acc[r][j] += a1 * lo_bf16(b[2 * j + 1]);
      }
    }
  for (int r = 0; r < 4; ++r)
    for (int j = 0; j < 16; ++j) tile[r * ldt + j] = accumulate ? tile[r * ldt + j] + acc[r][j] : acc[r][j];
}

// q8: the exact int32 dot of each 32-value block, then acc += float(dot) · (sa · sb) (the order every variant
// keeps, gemm_kernels.h).
void q8_gemm_4x16__scalar(int64_t kblocks, const int8_t* a, const int8_t* b, int64_t ldb, float* tile,
                          int64_t ldt, bool accumulate) {
  float acc[4][16] = {};
  for (int64_t kb = 0; kb < kblocks; ++kb, a += 36 * 4, b += 36 * ldb) {
    int32_t dot[4][16] = {};
    for (int g = 0; g < kQ8Block / 4; ++g)
      for (int r = 0; r < 4; ++r)
        for (int j = 0; j < 16; ++j)
          for (int i = 0; i < 4; ++i) dot[r][j] += int32_t(a[4 * (g * 4 + r) + i]) * b[4 * (g * ldb + j) + i];
    const float* sa = reinterpret_cast<const float*>(a + kQ8Block * 4);
    const float* sb = reinterpret_cast<const float*>(b + kQ8Block * ldb);
    for (int r = 0; r < 4; ++r)
      for (int j = 0; j < 16; ++j) acc[r][j] += float(dot[r][j]) * (sa[r] * sb[j]);
  }
  for (int r = 0; r < 4; ++r)
    for (int j = 0; j < 16; ++j) tile[r * ldt + j] = accumulate ? tile[r * ldt + j] + acc[r][j] : acc[r][j];
}

}  // namespace sure::kernels::gemm_detail
