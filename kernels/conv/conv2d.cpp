// Conv2d lowered onto the packed GEMM: weight packing (OIHW -> [cout, (ky, kx, ci)]), one GEMM per band of
// output rows on the band's HWC im2col, given to the GEMM by rows (packed straight into its A layout), with
// the epilogue fused (see conv.h).
#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <vector>

#include "kernels/check.h"
#include "kernels/conv/conv.h"
#include "kernels/parallel.h"
#include "kernels/profile/profile.h"

namespace sure::kernels {
namespace {

// The kernel name of this file's precondition messages (kernels/check.h).
constexpr char kKernel[] = "conv2d";

void copy_run(const float* src, float* dst, int64_t n, bool relu) {
  if (!relu) {
    std::memcpy(dst, src, sizeof(float) * n);
    return;
  }
  for (int64_t i = 0; i < n; ++i) dst[i] = src[i] > 0.0f ? src[i] : 0.0f;
}

// The im2col of output rows [oy0, ...) as the GEMM's A (an ARows source): A row i is output pixel
// (oy0 + i / ow, i % ow).
struct Im2col {
  const Conv2d& c;
  const float* x;
  int h, w, ow, oy0;
  bool relu;
};

// Columns [k0, k0 + n) of the im2col row of output pixel (oy, ox): the K = kh·kw·cin inputs of its window in
// (ky, kx, ci) order, zeros where the window leaves the image. Each ky is a run of kw·cin columns whose
// in-bounds kx range, [kx_lo, kx_hi)·cin, is contiguous in x.
void im2col_columns(const Im2col& g, int oy, int ox, int64_t k0, int n, float* out) {
  const Conv2d& c = g.c;
  const int64_t run = static_cast<int64_t>(c.kw) * c.cin;
  const int iy0 = oy * c.stride - c.pad, ix0 = ox * c.stride - c.pad;
  const int64_t lo = static_cast<int64_t>(std::max(0, -ix0)) * c.cin,
                hi = static_cast<int64_t>(std::min(c.kw, g.w - ix0)) * c.cin;
  for (int64_t k = k0, end = k0 + n; k < end;) {
    const int ky = static_cast<int>(k / run);
    const int64_t seg = ky * run, a = k - seg, b = std::min(end - seg, run);  // this run's columns [a, b)
    const int iy = iy0 + ky;
    float* o = out + (k - k0) - a;  // column j of the run at o[j]
    const int64_t va = iy < 0 || iy >= g.h ? b : std::clamp(lo, a, b), vb = std::clamp(hi, va, b);
    std::fill(o + a, o + va, 0.0f);
    if (vb > va) copy_run(g.x + (static_cast<int64_t>(iy) * g.w + ix0) * c.cin + va, o + va, vb - va, g.relu);
    std::fill(o + vb, o + b, 0.0f);
    k = seg + b;
  }
}

void im2col_fill(const void* ctx, int i0, int rows, int64_t k0, int n, float* out) {
  const Im2col& g = *static_cast<const Im2col*>(ctx);
  for (int r = 0; r < rows; ++r, out += n) {
    const int i = i0 + r;
    im2col_columns(g, g.oy0 + i / g.ow, i % g.ow, k0, n, out);
  }
}

}  // namespace

int conv2d_out_size(int in, int k, int stride, int pad) {
  return (in + 2 * pad - k) / stride + 1;
}

Conv2d pack_conv2d(const float* w_oihw, const float* bias, int cout, int cin, int kh, int kw, int stride,
                   int pad, WType type) {
  check(w_oihw != nullptr, kKernel, "pack_conv2d: null weights");
  check(cout > 0 && cin > 0 && kh > 0 && kw > 0, kKernel, "pack_conv2d: cout, cin, kh, kw must be positive");
  check(stride > 0 && pad >= 0, kKernel, "pack_conv2d: stride must be positive and pad non-negative");
  Conv2d c;
  c.cin = cin;
  c.cout = cout;
  c.kh = kh;
  c.kw = kw;
  c.stride = stride;
  c.pad = pad;
  const int64_t k = static_cast<int64_t>(kh) * kw * cin;
  std::vector<float> wt(static_cast<size_t>(cout) * k);
  for (int co = 0; co < cout; ++co)
    for (int ci = 0; ci < cin; ++ci)
      for (int ky = 0; ky < kh; ++ky)
        for (int kx = 0; kx < kw; ++kx)
          wt[co * k + (static_cast<int64_t>(ky) * kw + kx) * cin + ci] =
              w_oihw[((static_cast<int64_t>(co) * cin + ci) * kh + ky) * kw + kx];
  c.w = PackedMatrix::pack(wt.data(), k, cout, static_cast<int>(k), type);
  if (bias) c.bias.assign(bias, bias + cout);
  return c;
}

void conv2d(const Conv2d& conv, const float* x, int h, int w, float* y, Act act, int threads) {
  ConvParams p;
  p.act = act;
  conv2d(conv, x, h, w, y, p, threads);
}

void conv2d(const Conv2d& c, const float* x, int h, int w, float* y, const ConvParams& p, int threads) {
  ScopedOp timed(Op::conv);
  check(!c.w.empty() && c.w.n() == c.cout && c.w.k() == c.kh * c.kw * c.cin, kKernel,
        "conv2d: not a packed Conv2d");
  check(h >= 0 && w >= 0, kKernel, "conv2d: negative input size");
  const int oh = conv2d_out_size(h, c.kh, c.stride, c.pad), ow = conv2d_out_size(w, c.kw, c.stride, c.pad);
  if (h == 0 || w == 0 || oh <= 0 || ow <= 0) return;
  check(x && y, kKernel, "conv2d: null input or output");
  check(x != y, kKernel, "conv2d: the output must not overlap the input");
  Epilogue ep;
  ep.bias = c.bias.empty() ? nullptr : c.bias.data();
  ep.act = p.act;
  ep.ldr = c.cout;
  if (c.kh == 1 && c.kw == 1 && c.stride == 1 && c.pad == 0 && !p.relu_input) {
    ep.residual = p.residual;
    gemm(h * w, x, c.cin, c.w, y, c.cout, ep, threads);
    return;
  }
  const int64_t k = static_cast<int64_t>(c.kh) * c.kw * c.cin;
  const int64_t row_bytes = static_cast<int64_t>(ow) * k * static_cast<int64_t>(sizeof(float));
  const int64_t min_rows = (kConvMinBandPixels + ow - 1) / ow;
  const int rows_per_band =
      static_cast<int>(std::clamp<int64_t>(std::max(kConvBandBytes / row_bytes, min_rows), 1, oh));
  const int bands = (oh + rows_per_band - 1) / rows_per_band;
  const bool parallel_bands = threads > 1 && bands >= 2 * threads;
  const auto run_band = [&](int64_t b, int gemm_threads) {
    const int oy0 = static_cast<int>(b) * rows_per_band, oy1 = std::min(oh, oy0 + rows_per_band);
    const int m = (oy1 - oy0) * ow;
    const Im2col g{c, x, h, w, ow, oy0, p.relu_input};
    const int64_t out_off = static_cast<int64_t>(oy0) * ow * c.cout;
    Epilogue e = ep;
    e.residual = p.residual ? p.residual + out_off : nullptr;
    gemm(m, ARows{im2col_fill, &g}, c.w, y + out_off, c.cout, e, gemm_threads);
  };
  if (parallel_bands) {
    parallel_for(bands, threads, [&](int64_t b) { run_band(b, 1); });
  } else {
    for (int b = 0; b < bands; ++b) run_band(b, threads);
  }
}

}  // namespace sure::kernels
