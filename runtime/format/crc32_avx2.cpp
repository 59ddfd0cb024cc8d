// The PCLMULQDQ variant of CRC-32 (runtime/format/crc32.h), built with the AVX2 flags + PCLMUL
// (runtime/format/CMakeLists.txt).
#include <immintrin.h>

#include "runtime/format/crc32.h"

namespace sure::detail {
namespace {

// Carry-less multiplication folding (Intel, "Fast CRC Computation for Generic Polynomials Using PCLMULQDQ",
// bit-reflected constants of the IEEE polynomial). n >= 16·L and a multiple of 16; state as in crc32_tables.
__m128i fold(__m128i x, __m128i k, __m128i next) {
  const __m128i lo = _mm_clmulepi64_si128(x, k, 0x00);
  const __m128i hi = _mm_clmulepi64_si128(x, k, 0x11);
  return _mm_xor_si128(_mm_xor_si128(lo, hi), next);
}

uint32_t reduce(__m128i x1) {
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
uint32_t crc_clmul(const uint8_t* p, size_t n, uint32_t state, __m128i fold_lanes) {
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

}  // namespace

// Folds 8 lanes (4 below 128 bytes) over the bulk, a multiple of 16 bytes; the tail by the tables.
uint32_t crc32__pclmul(const uint8_t* p, size_t n, uint32_t state) {
  if (n < 64) return crc32_tables(p, n, state);
  const size_t bulk = n & ~size_t{15};
  state = bulk >= 128 ? crc_clmul<8>(p, bulk, state, _mm_set_epi64x(0x014a7fe880, 0x01e88ef372))
                      : crc_clmul<4>(p, bulk, state, _mm_set_epi64x(0x01c6e41596, 0x0154442bd4));
  return crc32_tables(p + bulk, n - bulk, state);
}

}  // namespace sure::detail
