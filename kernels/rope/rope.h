// Rotary position embeddings, in place on token-major activations: x[t*ld_token + h*head_dim + d].
// The caller builds the tables per token: cos/sin [T, head_dim/2] (row stride head_dim/2).
//
// rope_rotate_half_2d (2D RoPE: the first half of head_dim rotates with the y angles, the second with the x
// angles; head_dim % 4 == 0): for half h in {0, 1}, Q = head_dim/4, j in [0, Q):
//     a = x[h·2Q + j], b = x[h·2Q + Q + j], c = cos[t][h·Q + j], s = sin[t][h·Q + j]
//     a' = a·c − b·s,  b' = b·c + a·s
// rope_interleaved (head_dim % 2 == 0): for i in [0, head_dim/2): (x[2i], x[2i+1]) *= e^{iθ}, c = cos[t][i]:
//     x[2i]' = x[2i]·c − x[2i+1]·s,  x[2i+1]' = x[2i+1]·c + x[2i]·s
// The vector variants fuse with FMA (differences to the references ~1 ulp). A head_dim the layout cannot take
// is a broken invariant: the call prints the reason and aborts.
#pragma once

#include <cstdint>

namespace sure::kernels {

void rope_rotate_half_2d(float* x, int64_t tokens, int heads, int head_dim, int64_t ld_token,
                         const float* cos, const float* sin);
void rope_interleaved(float* x, int64_t tokens, int heads, int head_dim, int64_t ld_token, const float* cos,
                      const float* sin);

void rope_rotate_half_2d_reference(float* x, int64_t tokens, int heads, int head_dim, int64_t ld_token,
                                   const float* cos, const float* sin);
void rope_interleaved_reference(float* x, int64_t tokens, int heads, int head_dim, int64_t ld_token,
                                const float* cos, const float* sin);

}  // namespace sure::kernels
