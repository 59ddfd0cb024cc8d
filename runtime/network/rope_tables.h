// Per-token cos/sin tables for the two RoPE kinds of the aggregator (layers/rope.py), in the layout of
// kernels/rope/rope.h: [tokens, head_dim/2] each. Token order per frame: `special` tokens, then ph×pw patches
// row-major.
#pragma once

namespace sure {

// Frame blocks, RotaryPositionEmbedding2D(frequency=100): special tokens at (y, x) = (0, 0), patch (r, c) at
// (r+1, c+1); entries [0, D/4) rotate by y, [D/4, D/2) by x, ω_j = 100^(−j/(D/4)) (fp32, as torch computes
// it).
void rope2d_table(int ph, int pw, int special, int head_dim, float* cos, float* sin);

// Global blocks, WanRotaryPosEmbed(head_dim=64, fhw_dim=[20,22,22], theta=1e4) for temporal index f: special
// token s at (f, s, s), patch (r, c) at (f, special+r, special+c); pair i < 10 rotates by f·θ^(−2i/20), i <
// 21 by h·θ^(−2(i−10)/22), else w·θ^(−2(i−21)/22); angles in float64 as the official table, cos/sin rounded
// to fp32.
void rope3d_table(int f, int ph, int pw, int special, float* cos, float* sin);

}  // namespace sure
