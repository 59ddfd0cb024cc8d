// CRC-32 (IEEE 802.3, as in zip), slice-by-8.
#pragma once

#include <cstddef>
#include <cstdint>

namespace sure::wt {

uint32_t crc32(const void* data, size_t n, uint32_t crc = 0);

}  // namespace sure::wt
