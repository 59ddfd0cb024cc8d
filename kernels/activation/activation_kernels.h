// Registry of the activation variants (one per ISA level); activation.cpp dispatches, the tests loop over
// levels.
#pragma once

#include <cstdint>

#include "kernels/gemm/gemm.h"  // Act

namespace sure::kernels::detail {

void activate__avx2(Act act, float* x, int64_t n);    // 8-wide, buffered tail
void activate__avx512(Act act, float* x, int64_t n);  // 16-wide, masked tail

}  // namespace sure::kernels::detail
