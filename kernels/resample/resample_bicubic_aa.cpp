// Antialiased bicubic (a = −0.5) resize in fp32, following torch's separable CPU kernel
// (UpSampleKernel.cpp: _compute_indices_min_size_weights_aa, interpolate_aa_single_dim,
// separable_upsample_generic_Nd_kernel_impl): width pass first, then height, skipping an axis whose size is
// unchanged. Also the double-precision reference with the formula of lingbot-map-spec §1.3.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <vector>

#include "kernels/check.h"
#include "kernels/profile/profile.h"
#include "kernels/resample/resample.h"

namespace sure::kernels {
namespace {

// The kernel name of this file's precondition messages (kernels/check.h).
constexpr char kKernel[] = "resize_bicubic_aa";

// Keys' cubic convolution with a = −0.5, written as torch's cubic_convolution1/2 (same operation order); the
// double-precision reference evaluates it plainly.
double cubic_aa_f64(double x) {
  constexpr double a = -0.5;
  x = std::abs(x);
  if (x < 1.0) return ((a + 2.0) * x - (a + 3.0)) * x * x + 1.0;
  if (x < 2.0) return ((a * x - 5.0 * a) * x + 8.0 * a) * x - 4.0 * a;
  return 0.0;
}

// The fp32 weights as torch's AVX2 CPU build evaluates them: GCC contracts the two polynomials into FMAs
// there, so std::fma (exact on every machine) matches the golden dino_pos_embed more closely than separate
// multiplies and adds (the figures: docs/precision.md).
float cubic_aa_f32(float x) {
  constexpr float a = -0.5f;
  x = std::abs(x);
  if (x < 1.0f) return std::fma(std::fma(a + 2.0f, x, -(a + 3.0f)) * x, x, 1.0f);
  if (x < 2.0f) return std::fma(std::fma(std::fma(a, x, -5.0f * a), x, 8.0f * a), x, -4.0f * a);
  return 0.0f;
}

// Taps of one axis: output i reads input [start[i], start[i] + count[i]) with weights w[i*kmax + t].
template <class T>
struct Taps {
  std::vector<int> start, count;
  std::vector<T> w;
  int kmax = 0;
};

// fp32 weights exactly as torch computes them for a float tensor (mixed float/double expressions included).
Taps<float> taps_torch_f32(int in, int out) {
  Taps<float> t;
  const float scale = static_cast<float>(in) / static_cast<float>(out);
  const float support = (scale >= 1.0) ? static_cast<float>((4 * 0.5) * scale) : static_cast<float>(4 * 0.5);
  t.kmax = static_cast<int>(std::ceil(support)) * 2 + 1;
  t.start.resize(out);
  t.count.resize(out);
  t.w.assign(static_cast<size_t>(out) * t.kmax, 0.0f);
  const float invscale = (scale >= 1.0) ? static_cast<float>(1.0 / scale) : 1.0f;
  for (int i = 0; i < out; ++i) {
    const float center = static_cast<float>(scale * (i + 0.5));
    const int64_t xmin = std::max(static_cast<int64_t>(center - support + 0.5), int64_t{0});
    int64_t xsize = std::min(static_cast<int64_t>(center + support + 0.5), static_cast<int64_t>(in)) - xmin;
    xsize = std::clamp(xsize, int64_t{0}, static_cast<int64_t>(t.kmax));
    float* w = &t.w[static_cast<size_t>(i) * t.kmax];
    float total = 0.0f;
    for (int64_t j = 0; j < xsize; ++j) {
      const float arg = static_cast<float>((static_cast<float>(j + xmin) - center + 0.5) * invscale);
      w[j] = cubic_aa_f32(arg);
      total += w[j];
    }
    if (total != 0.0f)
      for (int64_t j = 0; j < xsize; ++j) w[j] /= total;
    t.start[i] = static_cast<int>(xmin);
    t.count[i] = static_cast<int>(xsize);
  }
  return t;
}

// The spec formula entirely in double.
Taps<double> taps_f64(int in, int out) {
  Taps<double> t;
  const double scale = static_cast<double>(in) / out;
  const double fs = std::max(scale, 1.0);
  const double support = 2.0 * fs;
  t.kmax = static_cast<int>(std::ceil(support)) * 2 + 1;
  t.start.resize(out);
  t.count.resize(out);
  t.w.assign(static_cast<size_t>(out) * t.kmax, 0.0);
  for (int i = 0; i < out; ++i) {
    const double center = scale * (i + 0.5);
    const int lo = std::max(static_cast<int>(center - support + 0.5), 0);
    const int hi = std::min(static_cast<int>(center + support + 0.5), in);
    const int n = std::clamp(hi - lo, 0, t.kmax);
    double* w = &t.w[static_cast<size_t>(i) * t.kmax];
    double total = 0.0;
    for (int j = 0; j < n; ++j) total += (w[j] = cubic_aa_f64((j + lo - center + 0.5) / fs));
    if (total != 0.0)
      for (int j = 0; j < n; ++j) w[j] /= total;
    t.start[i] = lo;
    t.count[i] = n;
  }
  return t;
}

// One separable pass over axis `stride`-spaced samples: y[o] = Σ_t w[o][t]·x[start+t], accumulated in T
// starting from the first product (torch: output = t0·w0; output += tj·wj).
// Shapes: x is [outer, n_in, inner] and y is [outer, n_out, inner] (inner = c for the width pass,
// inner = w·c for the height pass).
template <class T>
void pass(const float* x, float* y, int64_t outer, int n_in, int n_out, int64_t inner, const Taps<T>& t) {
  for (int64_t o = 0; o < outer; ++o) {
    const float* xs = x + o * n_in * inner;
    float* ys = y + o * n_out * inner;
    for (int i = 0; i < n_out; ++i) {
      const T* w = &t.w[static_cast<size_t>(i) * t.kmax];
      const float* src = xs + static_cast<int64_t>(t.start[i]) * inner;
      float* dst = ys + static_cast<int64_t>(i) * inner;
      for (int64_t e = 0; e < inner; ++e) {
        if (t.count[i] == 0) {
          dst[e] = 0.0f;
          continue;
        }
        T acc = static_cast<T>(src[e]) * w[0];
        for (int k = 1; k < t.count[i]; ++k)
          acc += static_cast<T>(src[static_cast<int64_t>(k) * inner + e]) * w[k];
        dst[e] = static_cast<float>(acc);
      }
    }
  }
}

template <class T, class MakeTaps>
void separable(const float* x, int h, int w, int c, float* y, int oh, int ow, MakeTaps make_taps) {
  check(h >= 0 && w >= 0 && c >= 0 && oh >= 0 && ow >= 0, kKernel, "negative size");
  if (oh == 0 || ow == 0 || c == 0) return;
  check(h > 0 && w > 0, kKernel, "empty input with a non-empty output");
  check(x && y && x != y, kKernel, "null or overlapping input/output");
  const int64_t row_in = static_cast<int64_t>(w) * c;
  if (h == oh && w == ow) {
    std::memcpy(y, x, sizeof(float) * h * row_in);
    return;
  }
  if (w == ow) {  // height only
    pass<T>(x, y, 1, h, oh, row_in, make_taps(h, oh));
    return;
  }
  if (h == oh) {  // width only
    pass<T>(x, y, h, w, ow, c, make_taps(w, ow));
    return;
  }
  std::vector<float> tmp(static_cast<size_t>(h) * ow * c);
  pass<T>(x, tmp.data(), h, w, ow, c, make_taps(w, ow));
  pass<T>(tmp.data(), y, 1, h, oh, static_cast<int64_t>(ow) * c, make_taps(h, oh));
}

}  // namespace

void resize_bicubic_aa(const float* x, int h, int w, int c, float* y, int oh, int ow) {
  ScopedOp timed(Op::resize);
  separable<float>(x, h, w, c, y, oh, ow, taps_torch_f32);
}

void resize_bicubic_aa_reference(const float* x, int h, int w, int c, float* y, int oh, int ow) {
  separable<double>(x, h, w, c, y, oh, ow, taps_f64);
}

}  // namespace sure::kernels
