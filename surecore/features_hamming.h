// The Hamming distances of feature matching (surecore/features.cpp): a registry family like the kernels'
// (kernels/registry.h), best first: POPCNT (features_hamming_avx2.cpp, built with the AVX2 flags + POPCNT,
// which every AVX2 CPU has), then the portable reference (libgcc's table-free popcount). The active ISA level
// (SURE_ISA, kernels::set_isa) and SURE_KERNELS choose. Integer counts: every variant gives the same result.
#pragma once

#include <bit>
#include <cstddef>
#include <cstdint>
#include <span>

#include "kernels/registry.h"
#include "surecore/features.h"

namespace sure::core {

// d[i·nb + j] = popcount(a[i] ^ b[j]) for i < na, j < nb.
using HammingMatrixFn = void (*)(const BinaryDescriptor* a, size_t na, const BinaryDescriptor* b, size_t nb,
                                 uint16_t* d);
std::span<const kernels::FnVariant<HammingMatrixFn>> HammingMatrixVariants();
inline const kernels::FnVariant<HammingMatrixFn>& SelectHammingMatrix() {
  return *kernels::select_variant(HammingMatrixVariants());
}

namespace detail {
// The loop of every variant, compiled once per variant file with that file's flags. Internal linkage
// (static), so the linker never merges one file's copy into another.
static inline void hamming_matrix_loop(const BinaryDescriptor* a, size_t na, const BinaryDescriptor* b,
                                       size_t nb, uint16_t* d) {
  for (size_t i = 0; i < na; ++i) {
    const BinaryDescriptor& x = a[i];
    for (size_t j = 0; j < nb; ++j) {
      const BinaryDescriptor& y = b[j];
      d[i * nb + j] = static_cast<uint16_t>(std::popcount(x[0] ^ y[0]) + std::popcount(x[1] ^ y[1]) +
                                            std::popcount(x[2] ^ y[2]) + std::popcount(x[3] ^ y[3]));
    }
  }
}
void hamming_matrix__avx2(const BinaryDescriptor* a, size_t na, const BinaryDescriptor* b, size_t nb,
                          uint16_t* d);
}  // namespace detail

}  // namespace sure::core
