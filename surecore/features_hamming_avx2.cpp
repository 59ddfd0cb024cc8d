// The POPCNT variant of the Hamming matrix (surecore/features_hamming.h): the shared loop, compiled with the
// AVX2 flags and -mpopcnt (surecore/CMakeLists.txt).
#include "surecore/features_hamming.h"

namespace sure::core::detail {

void hamming_matrix__avx2(const BinaryDescriptor* a, size_t na, const BinaryDescriptor* b, size_t nb,
                          uint16_t* d) {
  hamming_matrix_loop(a, na, b, nb, d);
}

}  // namespace sure::core::detail
