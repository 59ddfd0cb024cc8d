#include "runtime/format/crc32.h"

#include <array>
#include <cstring>

#if defined(__x86_64__)
#include <immintrin.h>
#endif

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

// Slice-by-8 over the running (inverted) state.
uint32_t crc_tables(const uint8_t* p, size_t n, uint32_t state) {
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

#if defined(__x86_64__)
// Carry-less multiplication folding (Intel, "Fast CRC Computation for Generic Polynomials Using PCLMULQDQ",
// bit-reflected constants of the IEEE polynomial). n >= 16·L and a multiple of 16; state as in crc_tables.
__attribute__((target("pclmul,sse4.1"))) __m128i fold(__m128i x, __m128i k, __m128i next) {
  const __m128i lo = _mm_clmulepi64_si128(x, k, 0x00);
  const __m128i hi = _mm_clmulepi64_si128(x, k, 0x11);
  return _mm_xor_si128(_mm_xor_si128(lo, hi), next);
}

__attribute__((target("pclmul,sse4.1"))) uint32_t reduce(__m128i x1) {
  const __m128i k3k4 = _mm_set_epi64x(0x00ccaa009e, 0x01751997d0);
  const __m128i k5 = _mm_set_epi64x(0, 0x0163cd6124);
  const __m128i poly = _mm_set_epi64x(0x01f7011641, 0x01db710641);
  const __m128i mask = _mm_setr_epi32(~0, 0, ~0, 0);
  x1 = _mm_xor_si128(_mm_srli_si128(x1, 8), _mm_clmulepi64_si128(x1, k3k4, 0x10));  // 128 -> 96 bits
  x1 = _mm_xor_si128(_mm_clmulepi64_si128(_mm_and_si128(x1, mask), k5, 0x00), _mm_srli_si128(x1, 4));
  __m128i b = _mm_clmulepi64_si128(_mm_and_si128(x1, mask), poly, 0x10);  // Barrett reduction
  b = _mm_clmulepi64_si128(_mm_and_si128(b, mask), poly, 0x00);
  return static_cast<uint32_t>(_mm_extract_epi32(_mm_xor_si128(x1, b), 1));
}

// Folds L lanes of 16 bytes over the buffer (the constants x^(128·L ± 32) mod P, reflected), then the lanes
// into one and the 16-byte tail into that.
template <int L>
__attribute__((target("pclmul,sse4.1"))) uint32_t crc_clmul(const uint8_t* p, size_t n, uint32_t state,
                                                            __m128i fold_lanes) {
  const auto at = [&p](int i) { return _mm_loadu_si128(reinterpret_cast<const __m128i*>(p) + i); };
  __m128i x[L];
  for (int i = 0; i < L; ++i) x[i] = at(i);
  x[0] = _mm_xor_si128(x[0], _mm_cvtsi32_si128(static_cast<int>(state)));
  for (p += 16 * L, n -= 16 * L; n >= 16 * L; p += 16 * L, n -= 16 * L)
    for (int i = 0; i < L; ++i) x[i] = fold(x[i], fold_lanes, at(i));
  const __m128i k3k4 = _mm_set_epi64x(0x00ccaa009e, 0x01751997d0);
  __m128i acc = x[0];
  for (int i = 1; i < L; ++i) acc = fold(acc, k3k4, x[i]);
  for (; n >= 16; p += 16, n -= 16) acc = fold(acc, k3k4, at(0));
  return reduce(acc);
}

// The same folding on 512-bit registers (VPCLMULQDQ): 4 registers of 4 lanes each, 256 bytes a step, then
// their 16 lanes in order into one. n >= 256 and a multiple of 16.
#define SURE_CRC_AVX512 __attribute__((target("avx512f,avx512vl,vpclmulqdq,pclmul,sse4.1")))
SURE_CRC_AVX512 __m512i load512(const uint8_t* p, int i) {
  return _mm512_loadu_si512(reinterpret_cast<const __m512i*>(p) + i);
}

SURE_CRC_AVX512 uint32_t crc_vpclmul(const uint8_t* p, size_t n, uint32_t state) {
  const __m512i k = _mm512_set_epi64(0x01322d1430, 0x011542778a, 0x01322d1430, 0x011542778a, 0x01322d1430,
                                     0x011542778a, 0x01322d1430, 0x011542778a);  // x^(2048 ± 32)
  __m512i x[4] = {
      _mm512_xor_si512(load512(p, 0), _mm512_zextsi128_si512(_mm_cvtsi32_si128(static_cast<int>(state)))),
      load512(p, 1), load512(p, 2), load512(p, 3)};
  for (p += 256, n -= 256; n >= 256; p += 256, n -= 256)
    for (int i = 0; i < 4; ++i)
      x[i] = _mm512_ternarylogic_epi64(_mm512_clmulepi64_epi128(x[i], k, 0x00),
                                       _mm512_clmulepi64_epi128(x[i], k, 0x11), load512(p, i),
                                       0x96);  // a ^ b ^ c
  const __m128i k3k4 = _mm_set_epi64x(0x00ccaa009e, 0x01751997d0);
  alignas(64) __m128i lanes[16];
  for (int i = 0; i < 4; ++i) _mm512_store_si512(reinterpret_cast<__m512i*>(lanes) + i, x[i]);
  __m128i acc = lanes[0];
  for (int i = 1; i < 16; ++i) acc = fold(acc, k3k4, lanes[i]);
  for (; n >= 16; p += 16, n -= 16)
    acc = fold(acc, k3k4, _mm_loadu_si128(reinterpret_cast<const __m128i*>(p)));
  return reduce(acc);
}

const bool kHaveVpclmul = __builtin_cpu_supports("vpclmulqdq") && __builtin_cpu_supports("avx512f") &&
                          __builtin_cpu_supports("avx512vl");
const bool kHaveClmul = __builtin_cpu_supports("pclmul") && __builtin_cpu_supports("sse4.1");
#endif

}  // namespace

uint32_t crc32(const void* data, size_t n, uint32_t crc) {
  const auto* p = static_cast<const uint8_t*>(data);
  uint32_t state = ~crc;
#if defined(__x86_64__)
  if (kHaveClmul && n >= 64) {
    const size_t bulk = n & ~size_t{15};
    state = kHaveVpclmul && bulk >= 256 ? crc_vpclmul(p, bulk, state)
            : bulk >= 128 ? crc_clmul<8>(p, bulk, state, _mm_set_epi64x(0x014a7fe880, 0x01e88ef372))
                          : crc_clmul<4>(p, bulk, state, _mm_set_epi64x(0x01c6e41596, 0x0154442bd4));
    p += bulk;
    n -= bulk;
  }
#endif
  return ~crc_tables(p, n, state);
}

}  // namespace sure
