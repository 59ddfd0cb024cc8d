// Row normalisations: LayerNorm and softmax, fp32, one row at a time (rows are independent, so the result
// never depends on `threads`).
//
// layernorm: two passes in fp32 like PyTorch's CPU kernel: mean = Σx/dim, var = Σ(x−mean)²/dim (biased),
// y = (x − mean)·rsqrt(var + eps)·gamma + beta; gamma / beta may be null (non-affine). y may == x (same ld).
// softmax_rows: in place, x = exp(x − max)/Σexp(x − max) per row; a row whose entries are all −inf becomes 0.
#pragma once

#include <cstdint>

namespace sure::kernels {

void layernorm(int64_t rows, int64_t dim, const float* x, int64_t ldx, const float* gamma, const float* beta,
               float eps, float* y, int64_t ldy, int threads = 1);
void softmax_rows(int64_t rows, int64_t n, float* x, int64_t ld, int threads = 1);

// Scalar references, accumulating in double.
void layernorm_reference(int64_t rows, int64_t dim, const float* x, int64_t ldx, const float* gamma,
                         const float* beta, float eps, float* y, int64_t ldy);
void softmax_reference(int64_t rows, int64_t n, float* x, int64_t ld);

}  // namespace sure::kernels
