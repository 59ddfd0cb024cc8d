#include "kernels/activation/activation_kernels.h"
#include "kernels/math/vmath.h"

namespace sure::kernels::detail {

void activate__avx512(Act act, float* x, int64_t n) {
  switch (act) {
    case Act::none:
      return;
    case Act::relu:
      return vmath::map16(x, x, n, vmath::relu16);
    case Act::gelu:
      return vmath::map16(x, x, n, vmath::gelu16);
    case Act::silu:
      return vmath::map16(x, x, n, vmath::silu16);
  }
}

}  // namespace sure::kernels::detail
