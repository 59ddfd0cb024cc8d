// Elementwise activations, in place: one algorithm, cascading vector widths (16 / 8 / scalar tail).
// GELU is the exact-erf form 0.5·x·(1 + erf(x/√2)); SiLU is x·σ(x); ReLU is max(x, 0).
// The math functions and their maximum errors are documented in kernels/math/vmath.h.
#pragma once

#include <cstdint>

#include "kernels/gemm/gemm.h"  // Act

namespace sure::kernels {

void activate(Act act, float* x, int64_t n);            // the selected variant (activation_kernels.h)
void activate_reference(Act act, float* x, int64_t n);  // scalar reference (std::erf, std::exp)

}  // namespace sure::kernels
