// Reference convolutions: straightforward loops over the unpacked PyTorch weights, double accumulation.
#include <cstdint>
#include <vector>

#include "kernels/activation/activation.h"
#include "kernels/conv/conv.h"

namespace sure::kernels {

void conv2d_reference(const float* w_oihw, const float* bias, int cout, int cin, int kh, int kw, int stride,
                      int pad, const float* x, int h, int w, float* y, const ConvParams& p) {
  const int oh = conv2d_out_size(h, kh, stride, pad), ow = conv2d_out_size(w, kw, stride, pad);
  for (int oy = 0; oy < oh; ++oy)
    for (int ox = 0; ox < ow; ++ox) {
      float* out = y + (static_cast<int64_t>(oy) * ow + ox) * cout;
      for (int co = 0; co < cout; ++co) {
        double acc = 0.0;
        for (int ky = 0; ky < kh; ++ky) {
          const int iy = oy * stride - pad + ky;
          if (iy < 0 || iy >= h) continue;
          for (int kx = 0; kx < kw; ++kx) {
            const int ix = ox * stride - pad + kx;
            if (ix < 0 || ix >= w) continue;
            for (int ci = 0; ci < cin; ++ci) {
              float v = x[(static_cast<int64_t>(iy) * w + ix) * cin + ci];
              if (p.relu_input && v < 0.0f) v = 0.0f;
              acc +=
                  static_cast<double>(w_oihw[((static_cast<int64_t>(co) * cin + ci) * kh + ky) * kw + kx]) *
                  v;
            }
          }
        }
        out[co] = static_cast<float>(acc + (bias ? bias[co] : 0.0));
      }
      activate_reference(p.act, out, cout);
      if (p.residual) {
        const float* r = p.residual + (static_cast<int64_t>(oy) * ow + ox) * cout;
        for (int co = 0; co < cout; ++co) out[co] += r[co];
      }
    }
}

void conv_transpose2d_reference(const float* w_iohw, const float* bias, int cin, int cout, int k,
                                const float* x, int h, int w, float* y, Act act) {
  const int ow = w * k;
  for (int oy = 0; oy < h * k; ++oy)
    for (int ox = 0; ox < ow; ++ox) {
      const int iy = oy / k, dy = oy % k, ix = ox / k, dx = ox % k;
      float* out = y + (static_cast<int64_t>(oy) * ow + ox) * cout;
      for (int co = 0; co < cout; ++co) {
        double acc = bias ? bias[co] : 0.0;
        for (int ci = 0; ci < cin; ++ci)
          acc += static_cast<double>(w_iohw[((static_cast<int64_t>(ci) * cout + co) * k + dy) * k + dx]) *
                 x[(static_cast<int64_t>(iy) * w + ix) * cin + ci];
        out[co] = static_cast<float>(acc);
      }
      activate_reference(act, out, cout);
    }
}

}  // namespace sure::kernels
