// Image / feature-map resampling, HWC (channels last) layout. Three resizers, each matching one reference
// library to the last bit it can:
//
// 1. resize_bilinear_align_corners: PyTorch F.interpolate(mode="bilinear", align_corners=True) on an NCHW
// float
//    tensor (the DPT head's fusion and output resizes). Per axis, source coordinate s = i·(in−1)/(out−1) in
//    float, i0 = ⌊s⌋, i1 = min(i0+1, in−1), λ1 = s − i0, λ0 = 1 − λ1 (an axis of unchanged size is copied),
//    and
//        y = (x[i0][j0]·μ0 + x[i0][j1]·μ1)·λ0 + (x[i1][j0]·μ0 + x[i1][j1]·μ1)·λ1        (μ: column weights)
//    evaluated in exactly this order in fp32 without FMA, so every ISA variant is bit-identical to the
//    reference and to torch's generic (NCHW) CPU kernel.
//
// 2. resize_bicubic_aa: F.interpolate(mode="bicubic", antialias=True, align_corners=False) in fp32 (the DINO
//    position-embedding resize). Separable like torch's CPU kernel: the width pass first (skipped when the
//    width is unchanged), then the height pass, each through an fp32 intermediate. Per axis with scale =
//    in/out: support = 2·max(scale, 1); centre c = scale·(i + 0.5); taps j ∈ [⌊c − support + 0.5⌋, ⌊c +
//    support + 0.5⌋) ∩ [0, in); w_j = cubic((j − c + 0.5)/max(scale, 1)) with Keys' a = −0.5, normalised to
//    sum 1; weights and sums in fp32 with torch's order of operations (the cubic polynomial FMA-contracted as
//    in torch's AVX2 build); its agreement with the golden DINO pos-embed: docs/precision.md.
//
// 3. resize_bicubic_pillow_u8: Pillow's Image.resize(size, Image.BICUBIC) on 8-bit images (preprocessing).
//    Pillow's ImagingResample: the same antialiased a = −0.5 cubic with double-precision coefficients rounded
//    to 22-bit fixed point, a horizontal pass then a vertical pass through a uint8 intermediate, each output
//    (Σ k·v + 2^21) >> 22 clamped to [0, 255]. Bit-exact with Pillow.
#pragma once

#include <cstdint>

namespace sure::kernels {

// x [h, w, c] -> y [oh, ow, c]; y must not overlap x. Rows are split over `threads` (results are independent
// of the thread count). Dispatched on active_isa(): scalar, AVX2 and AVX-512 variants, all bit-identical.
void resize_bilinear_align_corners(const float* x, int h, int w, int c, float* y, int oh, int ow,
                                   int threads = 1);
// Output rows [row0, row1) only, into y = [row1 - row0, ow, c] (each row as the whole resize computes it).
void resize_bilinear_align_corners_rows(const float* x, int h, int w, int c, float* y, int oh, int ow,
                                        int row0, int row1, int threads = 1);
// Straightforward loops computing the same formula; the test oracle for every variant.
void resize_bilinear_align_corners_reference(const float* x, int h, int w, int c, float* y, int oh, int ow);

// x [h, w, c] -> y [oh, ow, c] (fp32, torch's antialiased bicubic). y must not overlap x.
void resize_bicubic_aa(const float* x, int h, int w, int c, float* y, int oh, int ow);
// The same filter with weights computed and accumulated in double (the formula of lingbot-map-spec §1.3);
// differs from resize_bicubic_aa by fp32 rounding only. Test oracle.
void resize_bicubic_aa_reference(const float* x, int h, int w, int c, float* y, int oh, int ow);

// Interleaved 8-bit image [h, w, channels] (channels 1..4) -> out [oh, ow, channels], Pillow BICUBIC
// bit-exact. Note the (width, height) argument order, as in PIL's Image.size. out must not overlap rgb.
void resize_bicubic_pillow_u8(const uint8_t* rgb, int w, int h, int channels, uint8_t* out, int ow, int oh);

}  // namespace sure::kernels
