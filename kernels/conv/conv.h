// 2-D convolutions on HWC (channels-last) feature maps, lowered onto the packed GEMM (kernels/gemm/gemm.h).
//
// Conv2d: y[oy, ox, co] = act(bias[co] + Σ_{ky,kx,ci} W[co][ci][ky][kx] · x'[oy·s − p + ky, ox·s − p + kx,
// ci])
// (+ residual[oy, ox, co]), with x' = x, or relu(x) when ConvParams::relu_input is set, and zero padding.
// Weights come from PyTorch's Conv2d layout OIHW and are packed once as the GEMM matrix W'[co][k] with
// k = (ky·kw + kx)·cin + ci, which is the order of an HWC im2col row:
//
//     im2col row of output pixel (oy, ox):  [ky=0: kx=0: ci 0..cin-1 | kx=1: ... | ... ] [ky=1: ...] ...
//
// Lowering:
// - 1×1, stride 1, pad 0: Y[HW, cout] = X[HW, cin] · W'ᵀ directly on the input (no copy).
// - Anything else (3×3 s1 p1, 3×3 s2 p1, 14×14 s14 patch embedding, ...): one GEMM per band of output rows
//   (about kConvBandBytes of im2col per band, but at least kConvMinBandPixels GEMM rows so the packed weights
//   are reused) with bias / activation / residual fused in the GEMM epilogue. The band's im2col is never
//   stored: the GEMM takes A by rows (ARows, gemm.h) and asks for one micro-panel's rows of one K block at a
//   time, which are gathered from x (contiguous runs of the in-bounds kw·cin inputs of each ky, zeros
//   elsewhere) into a few KB of L1 and packed at once into the GEMM's A layout.
// Threads: bands are fixed by the shape alone; they run in parallel (one single-threaded GEMM each) when
// there are at least `threads` of them, else one after another with a threaded GEMM. Every output element is
// reduced in the GEMM's fixed order either way, so results are identical for any thread count.
//
// ConvTranspose2d with kernel == stride == k (DPT resize layers 4×4/4 and 2×2/2): no overlap, so
//     y[iy·k + dy, ix·k + dx, co] = act(bias[co] + Σ_ci x[iy, ix, ci] · W[ci][co][dy][dx])
// is one GEMM  T[HW, (dy, dx, co)] = X[HW, cin] · W''ᵀ  with W''[(dy·k + dx)·cout + co][ci] (packed from
// PyTorch's IOHW) and the bias expanded to k·k·cout columns, followed by a scatter: for each input pixel and
// dy, the k·cout values (dx, co) are one contiguous run of output row iy·k + dy. Done in bands of input rows
// (bounded scratch).
#pragma once

#include <cstdint>
#include <vector>

#include "kernels/gemm/gemm.h"

namespace sure::kernels {

inline constexpr int64_t kConvBandBytes = int64_t{1}
                                          << 20;  // im2col (the GEMM's packed A) / scatter per band
inline constexpr int kConvMinBandPixels = 128;    // but at least this many GEMM rows per band (weight reuse)

struct Conv2d {
  PackedMatrix w;           // [cout, kh·kw·cin]
  std::vector<float> bias;  // [cout] or empty
  int cin = 0, cout = 0, kh = 0, kw = 0, stride = 1, pad = 0;
};

struct ConvParams {
  Act act = Act::none;
  bool relu_input = false;          // convolve relu(x) instead of x (the DPT residual conv unit)
  const float* residual = nullptr;  // [oh, ow, cout] added after the activation, or null; may be y itself
};

int conv2d_out_size(int in, int k, int stride, int pad);

// w_oihw: [cout, cin, kh, kw]; bias: [cout] or null.
Conv2d pack_conv2d(const float* w_oihw, const float* bias, int cout, int cin, int kh, int kw, int stride,
                   int pad, WType type);

// x: [h, w, cin] -> y: [oh, ow, cout]; y must not overlap x.
void conv2d(const Conv2d& conv, const float* x, int h, int w, float* y, Act act, int threads);
void conv2d(const Conv2d& conv, const float* x, int h, int w, float* y, const ConvParams& params,
            int threads);

// Plain loops on the unpacked OIHW weights (double accumulation); the test oracle.
void conv2d_reference(const float* w_oihw, const float* bias, int cout, int cin, int kh, int kw, int stride,
                      int pad, const float* x, int h, int w, float* y, const ConvParams& params);

struct ConvTranspose2d {
  PackedMatrix w;           // [k·k·cout, cin]
  std::vector<float> bias;  // [k·k·cout] (bias[co] repeated per (dy, dx)) or empty
  int cin = 0, cout = 0, k = 0;
};

// w_iohw: [cin, cout, k, k]; bias: [cout] or null. Kernel size == stride == k, no padding.
ConvTranspose2d pack_conv_transpose2d(const float* w_iohw, const float* bias, int cin, int cout, int k,
                                      WType type);

// x: [h, w, cin] -> y: [h·k, w·k, cout]; y must not overlap x.
void conv_transpose2d(const ConvTranspose2d& conv, const float* x, int h, int w, float* y, Act act,
                      int threads);

void conv_transpose2d_reference(const float* w_iohw, const float* bias, int cin, int cout, int k,
                                const float* x, int h, int w, float* y, Act act);

}  // namespace sure::kernels
