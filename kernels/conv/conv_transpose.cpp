// ConvTranspose2d with kernel == stride: one GEMM per band of input rows into a thread-local scratch
// T[(iy, ix), (dy, dx, co)], then a scatter of contiguous k·cout runs into the output (see conv.h).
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
constexpr char kKernel[] = "conv_transpose2d";

std::vector<float>& band_scratch() {
  thread_local std::vector<float> s;
  return s;
}

}  // namespace

ConvTranspose2d pack_conv_transpose2d(const float* w_iohw, const float* bias, int cin, int cout, int k,
                                      WType type) {
  check(w_iohw != nullptr, kKernel, "pack_conv_transpose2d: null weights");
  check(cin > 0 && cout > 0 && k > 0, kKernel, "pack_conv_transpose2d: cin, cout, k must be positive");
  ConvTranspose2d c;
  c.cin = cin;
  c.cout = cout;
  c.k = k;
  const int n = k * k * cout;
  std::vector<float> wt(static_cast<size_t>(n) * cin);
  for (int ci = 0; ci < cin; ++ci)
    for (int co = 0; co < cout; ++co)
      for (int dy = 0; dy < k; ++dy)
        for (int dx = 0; dx < k; ++dx)
          wt[(static_cast<int64_t>(dy * k + dx) * cout + co) * cin + ci] =
              w_iohw[((static_cast<int64_t>(ci) * cout + co) * k + dy) * k + dx];
  c.w = PackedMatrix::pack(wt.data(), cin, n, cin, type);
  if (bias) {
    c.bias.resize(n);
    for (int j = 0; j < k * k; ++j)
      std::copy(bias, bias + cout, c.bias.begin() + static_cast<int64_t>(j) * cout);
  }
  return c;
}

void conv_transpose2d(const ConvTranspose2d& c, const float* x, int h, int w, float* y, Act act,
                      int threads) {
  ScopedOp timed(Op::conv);
  check(!c.w.empty() && c.w.n() == c.k * c.k * c.cout && c.w.k() == c.cin, kKernel,
        "conv_transpose2d: not a packed ConvTranspose2d");
  check(h >= 0 && w >= 0, kKernel, "conv_transpose2d: negative input size");
  if (h == 0 || w == 0) return;
  check(x && y && x != y, kKernel, "conv_transpose2d: null or overlapping input/output");
  const int k = c.k, n = k * k * c.cout, ow = w * k;
  const int64_t run = static_cast<int64_t>(k) * c.cout;  // one (dx, co) run of an output row
  Epilogue ep;
  ep.bias = c.bias.empty() ? nullptr : c.bias.data();
  ep.act = act;
  const int64_t row_bytes = static_cast<int64_t>(w) * n * static_cast<int64_t>(sizeof(float));
  const int64_t min_rows = (kConvMinBandPixels + w - 1) / w;
  const int rows_per_band =
      static_cast<int>(std::clamp<int64_t>(std::max(kConvBandBytes / row_bytes, min_rows), 1, h));
  const int bands = (h + rows_per_band - 1) / rows_per_band;
  const bool parallel_bands = threads > 1 && bands >= 2 * threads;
  const auto run_band = [&](int64_t b, int gemm_threads) {
    const int iy0 = static_cast<int>(b) * rows_per_band, iy1 = std::min(h, iy0 + rows_per_band);
    const int m = (iy1 - iy0) * w;
    std::vector<float>& t = band_scratch();
    if (t.size() < static_cast<size_t>(m) * n) t.resize(static_cast<size_t>(m) * n);
    gemm(m, x + static_cast<int64_t>(iy0) * w * c.cin, c.cin, c.w, t.data(), n, ep, gemm_threads);
    for (int iy = iy0; iy < iy1; ++iy)
      for (int ix = 0; ix < w; ++ix) {
        const float* src = t.data() + (static_cast<int64_t>(iy - iy0) * w + ix) * n;
        for (int dy = 0; dy < k; ++dy)
          std::memcpy(y + ((static_cast<int64_t>(iy) * k + dy) * ow + static_cast<int64_t>(ix) * k) * c.cout,
                      src + dy * run, sizeof(float) * run);
      }
  };
  if (parallel_bands) {
    parallel_for(bands, threads, [&](int64_t b) { run_band(b, 1); });
  } else {
    for (int b = 0; b < bands; ++b) run_band(b, threads);
  }
}

}  // namespace sure::kernels
