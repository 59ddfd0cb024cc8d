#include "kernels/activation/activation_kernels.h"
#include "kernels/math/vmath.h"

namespace sure::kernels::detail {

void activate__avx2(Act act, float* x, int64_t n) {
  switch (act) {
    case Act::none:
      return;
    case Act::relu:
      return vmath::map8(x, x, n, vmath::relu8);
    case Act::gelu:
      return vmath::map8(x, x, n, vmath::gelu8);
    case Act::silu:
      return vmath::map8(x, x, n, vmath::silu8);
  }
}

}  // namespace sure::kernels::detail
