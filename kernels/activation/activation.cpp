#include "kernels/activation/activation.h"

#include "kernels/activation/activation_kernels.h"
#include "kernels/cpu.h"

namespace sure::kernels {

void activate(Act act, float* x, int64_t n) {
  if (act == Act::none || n <= 0) return;
  switch (active_isa()) {
#if defined(SURE_KERNELS_AVX512)
    case Isa::avx512:
      return detail::activate__avx512(act, x, n);
#endif
#if defined(SURE_KERNELS_AVX2)
    case Isa::avx2:
      return detail::activate__avx2(act, x, n);
#endif
    default:
      return activate_reference(act, x, n);
  }
}

}  // namespace sure::kernels
