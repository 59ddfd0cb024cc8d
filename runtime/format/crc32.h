// CRC-32 (IEEE 802.3, as in zip and the .surew v2 checksums): a one-function family of the kernel registry
// (kernels/registry.h), best first: carry-less multiplication folding on PCLMULQDQ (crc32_avx2.cpp, built
// with the AVX2 flags + PCLMUL, which every AVX2 CPU has), then the scalar reference, slice-by-8.
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>

#include "kernels/registry.h"

namespace sure {

uint32_t crc32(const void* data, size_t n, uint32_t crc = 0);

// A variant: the running state (the CRC's inverted register) after n bytes at p.
using Crc32Fn = uint32_t (*)(const uint8_t* p, size_t n, uint32_t state);
std::span<const kernels::FnVariant<Crc32Fn>> Crc32Variants();

namespace detail {
uint32_t crc32_tables(const uint8_t* p, size_t n, uint32_t state);  // the reference, slice-by-8
uint32_t crc32__pclmul(const uint8_t* p, size_t n, uint32_t state);
}  // namespace detail

}  // namespace sure
