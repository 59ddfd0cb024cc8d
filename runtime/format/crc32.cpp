#include "runtime/format/crc32.h"

#include <array>
#include <cstring>

namespace sure {
namespace {

using Tables = std::array<std::array<uint32_t, 256>, 8>;

constexpr Tables make_tables() {
  Tables t{};
  for (uint32_t i = 0; i < 256; ++i) {
    uint32_t c = i;
    for (int k = 0; k < 8; ++k) c = (c & 1) ? 0xEDB88320u ^ (c >> 1) : c >> 1;
    t[0][i] = c;
  }
  for (uint32_t i = 0; i < 256; ++i)
    for (int s = 1; s < 8; ++s) t[s][i] = (t[s - 1][i] >> 8) ^ t[0][t[s - 1][i] & 0xFF];
  return t;
}

constexpr Tables kTables = make_tables();

using kernels::FnVariant;
using kernels::Isa;
constexpr FnVariant<Crc32Fn> kCrc32[] = {
    SURE_IF_AVX2({{"u32_crc32__pclmul", Isa::avx2}, detail::crc32__pclmul}){
        {"u32_crc32__scalar", Isa::scalar}, detail::crc32_tables},
};

}  // namespace

namespace detail {

uint32_t crc32_tables(const uint8_t* p, size_t n, uint32_t state) {
  while (n >= 8) {
    uint32_t lo, hi;
    std::memcpy(&lo, p, 4);
    std::memcpy(&hi, p + 4, 4);
    lo ^= state;
    state = kTables[7][lo & 0xFF] ^ kTables[6][(lo >> 8) & 0xFF] ^ kTables[5][(lo >> 16) & 0xFF] ^
            kTables[4][lo >> 24] ^ kTables[3][hi & 0xFF] ^ kTables[2][(hi >> 8) & 0xFF] ^
            kTables[1][(hi >> 16) & 0xFF] ^ kTables[0][hi >> 24];
    p += 8;
    n -= 8;
  }
  while (n--) state = kTables[0][(state ^ *p++) & 0xFF] ^ (state >> 8);
  return state;
}

}  // namespace detail

std::span<const FnVariant<Crc32Fn>> Crc32Variants() {
  return kCrc32;
}

uint32_t crc32(const void* data, size_t n, uint32_t crc) {
  return ~kernels::select_fn(Crc32Variants())(static_cast<const uint8_t*>(data), n, ~crc);
}

}  // namespace sure
