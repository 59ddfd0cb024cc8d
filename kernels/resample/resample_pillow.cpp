// Pillow-exact 8-bit BICUBIC resize (Image.resize(size, Image.BICUBIC), libImaging/Resample.c semantics):
// per axis, double-precision antialiased cubic coefficients (a = −0.5, support 2·max(scale, 1)), normalised,
// then rounded half away from zero to 22-bit fixed point; a horizontal pass over the rows the vertical pass
// needs, into a uint8 intermediate, then the vertical pass. Each sum starts at 2^21 (the rounding half) and
// the result is (sum >> 22) clamped to [0, 255]. An axis whose size is unchanged is skipped, as in Pillow
// (default box).
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <vector>

#include "kernels/check.h"
#include "kernels/resample/resample.h"

namespace sure::kernels {
namespace {

// The kernel name of this file's precondition messages (kernels/check.h).
constexpr char kKernel[] = "resize_bicubic_pillow_u8";

constexpr int kPrecisionBits = 32 - 8 - 2;

double pillow_bicubic(double x) {
  constexpr double a = -0.5;
  if (x < 0.0) x = -x;
  if (x < 1.0) return ((a + 2.0) * x - (a + 3.0)) * x * x + 1;
  if (x < 2.0) return (((x - 5) * x + 8) * x - 4) * a;
  return 0.0;
}

struct FixedTaps {
  std::vector<int> start, count;
  std::vector<int32_t> k;  // [out, kmax]
  int kmax = 0;
};

FixedTaps pillow_taps(int in, int out) {
  FixedTaps t;
  const double scale = static_cast<double>(static_cast<float>(in) - 0.0f) / out;  // box (0, in) as floats
  const double filterscale = std::max(scale, 1.0);
  const double support = 2.0 * filterscale;
  t.kmax = static_cast<int>(std::ceil(support)) * 2 + 1;
  t.start.resize(out);
  t.count.resize(out);
  t.k.assign(static_cast<size_t>(out) * t.kmax, 0);
  std::vector<double> w(t.kmax);
  for (int i = 0; i < out; ++i) {
    const double center = 0.0 + (i + 0.5) * scale;
    const double ss = 1.0 / filterscale;
    const int xmin = std::max(static_cast<int>(center - support + 0.5), 0);
    const int xmax = std::min(static_cast<int>(center + support + 0.5), in) - xmin;
    double ww = 0.0;
    for (int x = 0; x < xmax; ++x) ww += (w[x] = pillow_bicubic((x + xmin - center + 0.5) * ss));
    for (int x = 0; x < xmax; ++x) {
      const double v = (ww != 0.0 ? w[x] / ww : w[x]) * (1 << kPrecisionBits);
      t.k[static_cast<size_t>(i) * t.kmax + x] =
          v < 0 ? static_cast<int32_t>(-0.5 + v) : static_cast<int32_t>(0.5 + v);
    }
    t.start[i] = xmin;
    t.count[i] = xmax;
  }
  return t;
}

inline uint8_t clip8(int32_t v) {
  return static_cast<uint8_t>(std::clamp(v >> kPrecisionBits, 0, 255));
}

// Horizontal: rows [row0, row0 + rows) of src [*, w, ch] -> dst [rows, ow, ch]. Integer sums are exact, so
// the loop order is free; CH is a compile-time channel count (1..4) so the per-channel sums stay in
// registers.
template <int CH>
void horizontal(const uint8_t* src, int w, int row0, int rows, const FixedTaps& t, int ow, uint8_t* dst) {
  for (int yy = 0; yy < rows; ++yy) {
    const uint8_t* s = src + static_cast<int64_t>(row0 + yy) * w * CH;
    uint8_t* d = dst + static_cast<int64_t>(yy) * ow * CH;
    for (int xx = 0; xx < ow; ++xx) {
      const int32_t* k = &t.k[static_cast<size_t>(xx) * t.kmax];
      const uint8_t* p = s + static_cast<int64_t>(t.start[xx]) * CH;
      int32_t acc[CH];
      for (int c = 0; c < CH; ++c) acc[c] = 1 << (kPrecisionBits - 1);
      for (int x = 0; x < t.count[xx]; ++x)
        for (int c = 0; c < CH; ++c) acc[c] += p[x * CH + c] * k[x];
      for (int c = 0; c < CH; ++c) d[xx * CH + c] = clip8(acc[c]);
    }
  }
}

void horizontal(const uint8_t* src, int w, int ch, int row0, int rows, const FixedTaps& t, int ow,
                uint8_t* dst) {
  switch (ch) {
    case 1:
      return horizontal<1>(src, w, row0, rows, t, ow, dst);
    case 2:
      return horizontal<2>(src, w, row0, rows, t, ow, dst);
    case 3:
      return horizontal<3>(src, w, row0, rows, t, ow, dst);
    default:
      return horizontal<4>(src, w, row0, rows, t, ow, dst);
  }
}

// Vertical: src [*, w, ch] (row index shifted by -row0) -> dst [oh, w, ch]; whole rows are accumulated tap by
// tap.
void vertical(const uint8_t* src, int w, int ch, int row0, const FixedTaps& t, int oh, uint8_t* dst) {
  const int64_t row = static_cast<int64_t>(w) * ch;
  std::vector<int32_t> acc(row);
  for (int yy = 0; yy < oh; ++yy) {
    const int32_t* k = &t.k[static_cast<size_t>(yy) * t.kmax];
    const uint8_t* s = src + static_cast<int64_t>(t.start[yy] - row0) * row;
    std::fill(acc.begin(), acc.end(), 1 << (kPrecisionBits - 1));
    for (int y = 0; y < t.count[yy]; ++y) {
      const uint8_t* sy = s + y * row;
      const int32_t ky = k[y];
      for (int64_t e = 0; e < row; ++e) acc[e] += sy[e] * ky;
    }
    uint8_t* d = dst + yy * row;
    for (int64_t e = 0; e < row; ++e) d[e] = clip8(acc[e]);
  }
}

}  // namespace

void resize_bicubic_pillow_u8(const uint8_t* rgb, int w, int h, int channels, uint8_t* out, int ow, int oh) {
  check(channels >= 1 && channels <= 4, kKernel, "channels must be 1..4");
  check(w >= 0 && h >= 0 && ow >= 0 && oh >= 0, kKernel, "negative size");
  if (ow == 0 || oh == 0) return;
  check(w > 0 && h > 0, kKernel, "empty input with a non-empty output");
  check(rgb && out && rgb != out, kKernel, "null or overlapping input/output");
  const bool need_h = ow != w, need_v = oh != h;
  if (!need_h && !need_v) {
    std::memcpy(out, rgb, static_cast<size_t>(w) * h * channels);
    return;
  }
  if (!need_v) {
    horizontal(rgb, w, channels, 0, h, pillow_taps(w, ow), ow, out);
    return;
  }
  const FixedTaps tv = pillow_taps(h, oh);
  if (!need_h) {
    vertical(rgb, w, channels, 0, tv, oh, out);
    return;
  }
  // Only the source rows the vertical pass reads are resampled horizontally (as Pillow does).
  const int first = tv.start[0];
  const int last = tv.start[oh - 1] + tv.count[oh - 1];
  std::vector<uint8_t> tmp(static_cast<size_t>(last - first) * ow * channels);
  horizontal(rgb, w, channels, first, last - first, pillow_taps(w, ow), ow, tmp.data());
  vertical(tmp.data(), ow, channels, first, tv, oh, out);
}

}  // namespace sure::kernels
