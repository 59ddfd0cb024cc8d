#include "kernels/math/vmath.h"
#include "kernels/math/vmath_arrays.h"

namespace sure::kernels::detail {

void vmath_map__avx2(VFunc f, const float* x, float* y, int64_t n) {
  switch (f) {
    case VFunc::exp:
      return vmath::map8(x, y, n, vmath::exp8);
    case VFunc::exp2:
      return vmath::map8(x, y, n, vmath::exp2_8);
    case VFunc::erf:
      return vmath::map8(x, y, n, vmath::erf8);
    case VFunc::tanh:
      return vmath::map8(x, y, n, vmath::tanh8);
    case VFunc::sigmoid:
      return vmath::map8(x, y, n, vmath::sigmoid8);
  }
}

}  // namespace sure::kernels::detail
