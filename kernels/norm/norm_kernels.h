// Registry of the per-row norm variants (one per ISA level); norm.cpp dispatches and threads over rows.
#pragma once

#include <cstdint>

namespace sure::kernels::detail {

using LayerNormRowFn = void (*)(const float* x, int64_t dim, const float* gamma, const float* beta, float eps,
                                float* y);
using SoftmaxRowFn = void (*)(float* x, int64_t n);

void layernorm_row__ref(const float* x, int64_t dim, const float* gamma, const float* beta, float eps,
                        float* y);
void layernorm_row__avx2(const float* x, int64_t dim, const float* gamma, const float* beta, float eps,
                         float* y);
void layernorm_row__avx512(const float* x, int64_t dim, const float* gamma, const float* beta, float eps,
                           float* y);
void softmax_row__ref(float* x, int64_t n);
void softmax_row__avx2(float* x, int64_t n);
void softmax_row__avx512(float* x, int64_t n);

}  // namespace sure::kernels::detail
