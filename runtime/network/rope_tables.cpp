#include "runtime/network/rope_tables.h"

#include <cmath>

namespace sure {

void rope2d_table(int ph, int pw, int special, int head_dim, float* cos, float* sin) {
  const int quarter = head_dim / 4, half = head_dim / 2;
  const int tokens = special + ph * pw;
  for (int t = 0; t < tokens; ++t) {
    const int y = t < special ? 0 : (t - special) / pw + 1;
    const int x = t < special ? 0 : (t - special) % pw + 1;
    for (int j = 0; j < quarter; ++j) {
      const float exponent = static_cast<float>(2 * j) / static_cast<float>(half);
      const float inv_freq = 1.0f / std::pow(100.0f, exponent);
      const float ay = static_cast<float>(y) * inv_freq, ax = static_cast<float>(x) * inv_freq;
      cos[t * half + j] = std::cos(ay);
      sin[t * half + j] = std::sin(ay);
      cos[t * half + quarter + j] = std::cos(ax);
      sin[t * half + quarter + j] = std::sin(ax);
    }
  }
}

void rope3d_table(int f, int ph, int pw, int special, float* cos, float* sin) {
  constexpr int kPairs = 32, kT = 10, kH = 11;  // fhw_dim [20, 22, 22] / 2
  constexpr double kTheta = 10000.0;
  double freq[kPairs];
  for (int i = 0; i < kPairs; ++i) {
    if (i < kT)
      freq[i] = 1.0 / std::pow(kTheta, (2.0 * i) / 20.0);
    else if (i < kT + kH)
      freq[i] = 1.0 / std::pow(kTheta, (2.0 * (i - kT)) / 22.0);
    else
      freq[i] = 1.0 / std::pow(kTheta, (2.0 * (i - kT - kH)) / 22.0);
  }
  const int tokens = special + ph * pw;
  for (int t = 0; t < tokens; ++t) {
    const int h = t < special ? t : special + (t - special) / pw;
    const int w = t < special ? t : special + (t - special) % pw;
    for (int i = 0; i < kPairs; ++i) {
      const int pos = i < kT ? f : (i < kT + kH ? h : w);
      const double a = static_cast<double>(pos) * freq[i];
      cos[t * kPairs + i] = static_cast<float>(std::cos(a));
      sin[t * kPairs + i] = static_cast<float>(std::sin(a));
    }
  }
}

}  // namespace sure
