#include "surecore/features_hamming.h"

namespace sure::core {
namespace {

void hamming_matrix__scalar(const BinaryDescriptor* a, size_t na, const BinaryDescriptor* b, size_t nb,
                            uint16_t* d) {
  detail::hamming_matrix_loop(a, na, b, nb, d);
}

using kernels::FnVariant;
using kernels::Isa;
constexpr FnVariant<HammingMatrixFn> kHamming[] = {
    SURE_IF_AVX2({{"u16_hamming256_matrix__avx2", Isa::avx2}, detail::hamming_matrix__avx2}){
        {"u16_hamming256_matrix__scalar", Isa::scalar}, hamming_matrix__scalar},
};

}  // namespace

std::span<const kernels::FnVariant<HammingMatrixFn>> HammingMatrixVariants() {
  return kHamming;
}

}  // namespace sure::core
