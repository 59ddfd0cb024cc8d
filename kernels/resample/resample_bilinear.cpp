// resize_bilinear_align_corners: column tables once per call, then one row micro-kernel call per output row
// (rows split over threads; every row is computed the same way whatever the split).
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <vector>

#include "kernels/check.h"
#include "kernels/parallel.h"
#include "kernels/profile/profile.h"
#include "kernels/resample/resample.h"
#include "kernels/resample/resample_kernels.h"

namespace sure::kernels {
namespace {

// The kernel name of this file's precondition messages (kernels/check.h).
constexpr char kKernel[] = "resize_bilinear_align_corners";

// clang-format off
constexpr FnVariant<BilinearRowFn> kVariants[] = {
    SURE_IF_AVX512({{"f32_bilinear_row__avx512", Isa::avx512}, detail::f32_bilinear_row__avx512})
    SURE_IF_AVX2({{"f32_bilinear_row__avx2", Isa::avx2}, detail::f32_bilinear_row__avx2})
    SURE_IF_NEON({{"f32_bilinear_row__neon", Isa::neon}, detail::f32_bilinear_row__neon})
    {{"f32_bilinear_row__scalar", Isa::scalar}, detail::f32_bilinear_row__scalar},
};
// clang-format on

}  // namespace

std::span<const FnVariant<BilinearRowFn>> bilinear_row_variants() {
  return kVariants;
}

void resize_bilinear_align_corners(const float* x, int h, int w, int c, float* y, int oh, int ow,
                                   int threads) {
  resize_bilinear_align_corners_rows(x, h, w, c, y, oh, ow, 0, oh, threads);
}

void resize_bilinear_align_corners_rows(const float* x, int h, int w, int c, float* y, int oh, int ow,
                                        int row0, int row1, int threads) {
  ScopedOp timed(Op::resize);
  check(h >= 0 && w >= 0 && c >= 0 && oh >= 0 && ow >= 0, kKernel, "negative size");
  check(0 <= row0 && row0 <= row1 && row1 <= oh, kKernel, "row range outside the output");
  if (row0 == row1 || ow == 0 || c == 0) return;
  check(h > 0 && w > 0, kKernel, "empty input with a non-empty output");
  check(x && y && x != y, kKernel, "null or overlapping input/output");
  std::vector<int64_t> c0(ow), c1(ow);
  std::vector<float> m0(ow), m1(ow);
  for (int j = 0; j < ow; ++j) {
    int x0, x1;
    detail::bilinear_source_index(j, w, ow, &x0, &x1, &m0[j], &m1[j]);
    c0[j] = static_cast<int64_t>(x0) * c;
    c1[j] = static_cast<int64_t>(x1) * c;
  }
  const BilinearRowFn row = select_fn(bilinear_row_variants());
  const int64_t src_row = static_cast<int64_t>(w) * c, dst_row = static_cast<int64_t>(ow) * c;
  parallel_for(row1 - row0, threads, [&](int64_t i) {
    int y0, y1;
    detail::BilinearRow r;
    detail::bilinear_source_index(static_cast<int>(row0 + i), h, oh, &y0, &y1, &r.l0, &r.l1);
    r.r0 = x + y0 * src_row;
    r.r1 = x + y1 * src_row;
    r.c0 = c0.data();
    r.c1 = c1.data();
    r.m0 = m0.data();
    r.m1 = m1.data();
    r.ow = ow;
    r.c = c;
    r.out = y + i * dst_row;
    row(r);
  });
}

}  // namespace sure::kernels
