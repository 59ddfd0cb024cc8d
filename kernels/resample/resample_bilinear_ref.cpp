// Scalar bilinear (align_corners=True): the reference resize and the scalar row micro-kernel.
#include <algorithm>
#include <cstdint>

#include "kernels/resample/resample.h"
#include "kernels/resample/resample_kernels.h"

namespace sure::kernels {
namespace detail {

void f32_bilinear_row__scalar(const BilinearRow& r) {
  for (int j = 0; j < r.ow; ++j) {
    const float* a0 = r.r0 + r.c0[j];
    const float* a1 = r.r0 + r.c1[j];
    const float* b0 = r.r1 + r.c0[j];
    const float* b1 = r.r1 + r.c1[j];
    const float m0 = r.m0[j], m1 = r.m1[j];
    float* o = r.out + static_cast<int64_t>(j) * r.c;
    for (int ch = 0; ch < r.c; ++ch) {
      const float top = a0[ch] * m0 + a1[ch] * m1;
      const float bot = b0[ch] * m0 + b1[ch] * m1;
      o[ch] = top * r.l0 + bot * r.l1;
    }
  }
}

void bilinear_source_index(int i, int in, int out, int* i0, int* i1, float* l0, float* l1) {
  if (in == out) {
    *i0 = *i1 = i;
    *l0 = 1.0f;
    *l1 = 0.0f;
    return;
  }
  const float scale = out > 1 ? static_cast<float>(in - 1) / static_cast<float>(out - 1) : 0.0f;
  const float real = scale * static_cast<float>(i);
  const int idx = std::min(static_cast<int>(real), in - 1);
  *i0 = idx;
  *i1 = idx + (idx < in - 1 ? 1 : 0);
  *l1 = real - static_cast<float>(idx);
  *l0 = 1.0f - *l1;
}

}  // namespace detail

void resize_bilinear_align_corners_reference(const float* x, int h, int w, int c, float* y, int oh, int ow) {
  for (int i = 0; i < oh; ++i) {
    int y0, y1;
    float l0, l1;
    detail::bilinear_source_index(i, h, oh, &y0, &y1, &l0, &l1);
    for (int j = 0; j < ow; ++j) {
      int x0, x1;
      float m0, m1;
      detail::bilinear_source_index(j, w, ow, &x0, &x1, &m0, &m1);
      for (int ch = 0; ch < c; ++ch) {
        const auto at = [&](int yy, int xx) { return x[(static_cast<int64_t>(yy) * w + xx) * c + ch]; };
        const float top = at(y0, x0) * m0 + at(y0, x1) * m1;
        const float bot = at(y1, x0) * m0 + at(y1, x1) * m1;
        y[(static_cast<int64_t>(i) * ow + j) * c + ch] = top * l0 + bot * l1;
      }
    }
  }
}

}  // namespace sure::kernels
