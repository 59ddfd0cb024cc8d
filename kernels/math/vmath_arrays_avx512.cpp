#include "kernels/math/vmath.h"
#include "kernels/math/vmath_arrays.h"

namespace sure::kernels::detail {

void vmath_map__avx512(VFunc f, const float* x, float* y, int64_t n) {
  switch (f) {
    case VFunc::exp:
      return vmath::map16(x, y, n, vmath::exp16);
    case VFunc::exp2:
      return vmath::map16(x, y, n, vmath::exp2_16);
    case VFunc::erf:
      return vmath::map16(x, y, n, vmath::erf16);
    case VFunc::tanh:
      return vmath::map16(x, y, n, vmath::tanh16);
    case VFunc::sigmoid:
      return vmath::map16(x, y, n, vmath::sigmoid16);
  }
}

}  // namespace sure::kernels::detail
