// Scalar reference activations: the textbook formulas in fp32 with <cmath>.
#include <cmath>

#include "kernels/activation/activation.h"

namespace sure::kernels {

void activate_reference(Act act, float* x, int64_t n) {
  switch (act) {
    case Act::none:
      return;
    case Act::relu:
      for (int64_t i = 0; i < n; ++i) x[i] = x[i] < 0.0f ? 0.0f : x[i];
      return;
    case Act::gelu:
      for (int64_t i = 0; i < n; ++i) x[i] = 0.5f * x[i] * (1.0f + std::erf(x[i] * 0.70710678118654752f));
      return;
    case Act::silu:
      for (int64_t i = 0; i < n; ++i) x[i] = x[i] / (1.0f + std::exp(-x[i]));
      return;
  }
}

}  // namespace sure::kernels
