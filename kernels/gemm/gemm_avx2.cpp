// AVX2+FMA micro-kernels, 6 rows × 16 columns (BLIS's Haswell shape): 12 ymm accumulators, 2 panel loads and
// 6 broadcasts per k, which leaves 2 of the 16 ymm registers for the panel and 1 for the broadcast. The
// panel is 16 wide (one 64-byte line per k, read sequentially); on wider panels (a matrix packed for
// AVX-512) the driver runs the kernel on each 16-column slice.
// bf16 weights are widened to fp32 in registers (AVX2 has no bf16 dot product): the even element of a pair
// is its low half shifted up, the odd one its high half masked; the activations come pre-widened.
#include <immintrin.h>

#include <algorithm>
#include <cstring>

#include "kernels/gemm/gemm_kernels.h"
#include "kernels/gemm/q8_pack_avx2.h"

namespace sure::kernels::gemm_detail {
namespace {

#define SURE_ROWS_6(X) X(0) X(1) X(2) X(3) X(4) X(5)
#define SURE_ZERO(r) __m256 c##r##0 = _mm256_setzero_ps(), c##r##1 = _mm256_setzero_ps();
#define SURE_STORE(r)                                                     \
  if (accumulate) {                                                       \
    c##r##0 = _mm256_add_ps(c##r##0, _mm256_load_ps(tile + r * ldt));     \
    c##r##1 = _mm256_add_ps(c##r##1, _mm256_load_ps(tile + r * ldt + 8)); \
  }                                                                       \
  _mm256_store_ps(tile + r * ldt, c##r##0);                               \
  _mm256_store_ps(tile + r * ldt + 8, c##r##1);

}  // namespace

void f32_gemm_6x16__avx2(int64_t k, const float* a, const float* b, int64_t ldb, float* tile, int64_t ldt,
                         bool accumulate) {
  SURE_ROWS_6(SURE_ZERO)
#pragma GCC unroll 4
  for (int64_t p = 0; p < k; ++p, a += 6, b += ldb) {
    const __m256 b0 = _mm256_load_ps(b), b1 = _mm256_load_ps(b + 8);
#define SURE_FMA(r)                               \
  {                                               \
    const __m256 ar = _mm256_broadcast_ss(a + r); \
    c##r##0 = _mm256_fmadd_ps(ar, b0, c##r##0);   \
    c##r##1 = _mm256_fmadd_ps(ar, b1, c##r##1);   \
  }
    SURE_ROWS_6(SURE_FMA)
#undef SURE_FMA
  }
  SURE_ROWS_6(SURE_STORE)
}

namespace {

// f32_to_bf16 on 8 floats, as floats: the rounded bf16 in the high half, the low half zero (a NaN quieted).
__m256 round_bf16(__m256 v) {
  const __m256i u = _mm256_castps_si256(v), hi = _mm256_set1_epi32(static_cast<int>(0xffff0000u));
  const __m256i odd = _mm256_and_si256(_mm256_srli_epi32(u, 16), _mm256_set1_epi32(1));
  const __m256i rounded = _mm256_add_epi32(_mm256_add_epi32(u, _mm256_set1_epi32(0x7fff)), odd);
  const __m256i quiet = _mm256_or_si256(u, _mm256_set1_epi32(0x400000));
  const __m256i nan =
      _mm256_cmpgt_epi32(_mm256_and_si256(u, _mm256_set1_epi32(0x7fffffff)), _mm256_set1_epi32(0x7f800000));
  return _mm256_castsi256_ps(_mm256_and_si256(_mm256_blendv_epi8(rounded, quiet, nan), hi));
}

// The 6-row A micro-panel out[p*6 + r] = x[r][p], columns [0, k), zero past `rows` and past kvalid; kBf16:
// each value rounded to bf16 (the pre-widened pairs of bf16_gemm_6x16__avx2 are this layout: pair q's even
// values at 12q, its odd ones at 12q + 6). 8 columns at a time: the rows' 8-float runs transposed in
// registers as 8 rows (the last two zero), then column p's 6 values stored at out + 6p (8-float stores, each
// overwriting the previous one's 2 spare lanes; the last one split 4 + 2); the tail element by element.
template <bool kBf16>
void pack_a_6(const float* x, int64_t ldx, int rows, int64_t kvalid, int64_t k, float* out) {
  int64_t p = 0;
  for (; p + 8 <= kvalid; p += 8, out += 48) {
    __m256 r[6];
    for (int i = 0; i < 6; ++i) {
      r[i] = i < rows ? _mm256_loadu_ps(x + i * ldx + p) : _mm256_setzero_ps();
      if constexpr (kBf16) r[i] = round_bf16(r[i]);
    }
    const __m256 t0 = _mm256_unpacklo_ps(r[0], r[1]), t1 = _mm256_unpackhi_ps(r[0], r[1]);
    const __m256 t2 = _mm256_unpacklo_ps(r[2], r[3]), t3 = _mm256_unpackhi_ps(r[2], r[3]);
    const __m256 t4 = _mm256_unpacklo_ps(r[4], r[5]), t5 = _mm256_unpackhi_ps(r[4], r[5]);
    // Rows 6 and 7 are zero: their unpacks are zero too.
    const __m256 z = _mm256_setzero_ps();
    const __m256 u0 = _mm256_shuffle_ps(t0, t2, 0x44), u1 = _mm256_shuffle_ps(t0, t2, 0xEE);
    const __m256 u2 = _mm256_shuffle_ps(t1, t3, 0x44), u3 = _mm256_shuffle_ps(t1, t3, 0xEE);
    const __m256 u4 = _mm256_shuffle_ps(t4, z, 0x44), u5 = _mm256_shuffle_ps(t4, z, 0xEE);
    const __m256 u6 = _mm256_shuffle_ps(t5, z, 0x44), u7 = _mm256_shuffle_ps(t5, z, 0xEE);
    // Column c (c < 4) is the low half of (u_c, u_{c+4}), column c + 4 the high half.
    const __m256 c0 = _mm256_permute2f128_ps(u0, u4, 0x20), c1 = _mm256_permute2f128_ps(u1, u5, 0x20);
    const __m256 c2 = _mm256_permute2f128_ps(u2, u6, 0x20), c3 = _mm256_permute2f128_ps(u3, u7, 0x20);
    const __m256 c4 = _mm256_permute2f128_ps(u0, u4, 0x31), c5 = _mm256_permute2f128_ps(u1, u5, 0x31);
    const __m256 c6 = _mm256_permute2f128_ps(u2, u6, 0x31), c7 = _mm256_permute2f128_ps(u3, u7, 0x31);
    _mm256_storeu_ps(out, c0);
    _mm256_storeu_ps(out + 6, c1);
    _mm256_storeu_ps(out + 12, c2);
    _mm256_storeu_ps(out + 18, c3);
    _mm256_storeu_ps(out + 24, c4);
    _mm256_storeu_ps(out + 30, c5);
    _mm256_storeu_ps(out + 36, c6);
    _mm_storeu_ps(out + 42, _mm256_castps256_ps128(c7));
    _mm_storel_pi(reinterpret_cast<__m64*>(out + 46), _mm256_extractf128_ps(c7, 1));
  }
  for (; p < k; ++p, out += 6)
    for (int i = 0; i < 6; ++i) {
      const float v = i < rows && p < kvalid ? x[i * ldx + p] : 0.0f;
      out[i] = kBf16 ? bf16_to_f32(f32_to_bf16(v)) : v;
    }
}

}  // namespace

void f32_pack_a_6__avx2(const float* x, int64_t ldx, int rows, int64_t k, float* out) {
  pack_a_6<false>(x, ldx, rows, k, k, out);
}

// Per k pair: the even products first (panel values shifted up), then the odd ones (panel masked to its
// high halves), so only two widened panel vectors are live at a time; A comes pre-widened by its packer
// (bf16_pack_a_6__avx2), so its values are plain float broadcasts. The empty asm after each row's FMAs pins
// its accumulators to registers: without it GCC 12 keeps 5 of the 12 on the stack (an FMA with a memory
// operand and a store per k pair), which ran this kernel at 63 % of the FMA peak instead of 91 %.
void bf16_gemm_6x16__avx2(int64_t kpairs, const uint32_t* a, const uint16_t* b, int64_t ldb, float* tile,
                          int64_t ldt, bool accumulate) {
  SURE_ROWS_6(SURE_ZERO)
  const float* aw = reinterpret_cast<const float*>(a);
  for (int64_t q = 0; q < kpairs; ++q, aw += 12, b += ldb) {
    const __m256i* bv = reinterpret_cast<const __m256i*>(b);
    {
      const __m256 e0 = _mm256_castsi256_ps(_mm256_slli_epi32(_mm256_load_si256(bv), 16));
      const __m256 e1 = _mm256_castsi256_ps(_mm256_slli_epi32(_mm256_load_si256(bv + 1), 16));
#define SURE_EVEN(r)                               \
  {                                                \
    const __m256 ar = _mm256_broadcast_ss(aw + r); \
    c##r##0 = _mm256_fmadd_ps(ar, e0, c##r##0);    \
    c##r##1 = _mm256_fmadd_ps(ar, e1, c##r##1);    \
    __asm__("" : "+x"(c##r##0), "+x"(c##r##1));    \
  }
      SURE_ROWS_6(SURE_EVEN)
#undef SURE_EVEN
    }
    const __m256 hi = _mm256_castsi256_ps(_mm256_set1_epi32(static_cast<int>(0xffff0000u)));
    const __m256 o0 = _mm256_and_ps(_mm256_castsi256_ps(_mm256_load_si256(bv)), hi);
    const __m256 o1 = _mm256_and_ps(_mm256_castsi256_ps(_mm256_load_si256(bv + 1)), hi);
#define SURE_ODD(r)                                    \
  {                                                    \
    const __m256 ar = _mm256_broadcast_ss(aw + 6 + r); \
    c##r##0 = _mm256_fmadd_ps(ar, o0, c##r##0);        \
    c##r##1 = _mm256_fmadd_ps(ar, o1, c##r##1);        \
    __asm__("" : "+x"(c##r##0), "+x"(c##r##1));        \
  }
    SURE_ROWS_6(SURE_ODD)
#undef SURE_ODD
  }
  SURE_ROWS_6(SURE_STORE)
}

// The pre-widened A of bf16_gemm_6x16__avx2: pair q of row r as two floats holding the bf16-rounded values,
// a[q*12 + r] = bf16(x[r][2q]), a[q*12 + 6 + r] = bf16(x[r][2q+1]) (columns >= kvalid and rows >= rows 0).
void bf16_pack_a_6__avx2(const float* x, int64_t ldx, int rows, int kvalid, int64_t kpairs, uint32_t* a) {
  pack_a_6<true>(x, ldx, rows, kvalid, 2 * kpairs, reinterpret_cast<float*>(a));
}

// acc + the 4-k dots of 8 columns: vpmaddubsw(|a|, sign(b, a)) (16 int16 sums of 2 products), vpmaddwd with
// ones (8 int32 sums of 4). The empty asm pins acc to a register after the add, so that GCC keeps one add
// chain per accumulator instead of reassociating a block's 8 adds into a tree (which computes every product
// first and spills them).
static inline __m256i q8_dot4_add(__m256i acc, __m256i ua, __m256i a, __m256i b, __m256i ones) {
  acc = _mm256_add_epi32(acc, _mm256_madd_epi16(_mm256_maddubs_epi16(ua, _mm256_sign_epi8(b, a)), ones));
  __asm__("" : "+x"(acc));
  return acc;
}

// q8, 4 rows × 16 columns. Per group of 4 k and row: a's 4 bytes broadcast, vpmaddubsw(|a|, sign(b, a))
// gives 16 int16 sums of 2 products (|a| ≤ 128, |b| ≤ 127: at most 32512, never saturating), vpmaddwd with
// ones adds them in pairs to 8 int32 (one 4-k dot per column). The block's 8 int32 accumulators are the only
// ones in registers; the fp32 ones (float(dot) · (sa · sb) added per block, no FMA, as the scalar reference)
// live in an L1-resident array, which leaves registers for the panel, the broadcasts and the constant, so
// nothing spills. |a| is computed once per block (4 vpabsb on the micro-panel, into a stack copy) instead
// of once per row and group.
void q8_gemm_4x16__avx2(int64_t kblocks, const int8_t* a, const int8_t* b, int64_t ldb, float* tile,
                        int64_t ldt, bool accumulate) {
  alignas(32) float acc[4][16] = {};
  alignas(32) int8_t au[kQ8Block * 4];
  const __m256i ones = _mm256_set1_epi16(1);
  for (int64_t kb = 0; kb < kblocks; ++kb, a += 36 * 4, b += 36 * ldb) {
    for (int i = 0; i < 4; ++i)
      _mm256_store_si256(reinterpret_cast<__m256i*>(au) + i,
                         _mm256_abs_epi8(_mm256_loadu_si256(reinterpret_cast<const __m256i*>(a) + i)));
    __asm__("" ::: "memory");  // the broadcasts below read |a| back from memory (no register shuffles)
    __m256i d00 = _mm256_setzero_si256(), d01 = d00, d10 = d00, d11 = d00, d20 = d00, d21 = d00, d30 = d00,
            d31 = d00;
#pragma GCC unroll 8
    for (int g = 0; g < kQ8Block / 4; ++g) {
      const __m256i b0 = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(b + 4 * g * ldb));
      const __m256i b1 = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(b + 4 * g * ldb + 32));
#define SURE_DOT(r)                                                            \
  {                                                                            \
    int32_t bits, ubits;                                                       \
    std::memcpy(&bits, a + 4 * (g * 4 + r), 4);                                \
    std::memcpy(&ubits, au + 4 * (g * 4 + r), 4);                              \
    const __m256i ar = _mm256_set1_epi32(bits), ua = _mm256_set1_epi32(ubits); \
    d##r##0 = q8_dot4_add(d##r##0, ua, ar, b0, ones);                          \
    d##r##1 = q8_dot4_add(d##r##1, ua, ar, b1, ones);                          \
  }
      SURE_DOT(0) SURE_DOT(1) SURE_DOT(2) SURE_DOT(3)
#undef SURE_DOT
    }
    const float* sa = reinterpret_cast<const float*>(a + kQ8Block * 4);
    const float* sb = reinterpret_cast<const float*>(b + kQ8Block * ldb);
    const __m256 sb0 = _mm256_loadu_ps(sb), sb1 = _mm256_loadu_ps(sb + 8);
#define SURE_SCALE(r)                                                                                        \
  {                                                                                                          \
    const __m256 s = _mm256_broadcast_ss(sa + r);                                                            \
    _mm256_store_ps(acc[r], _mm256_add_ps(_mm256_load_ps(acc[r]), _mm256_mul_ps(_mm256_cvtepi32_ps(d##r##0), \
                                                                                _mm256_mul_ps(s, sb0))));    \
    _mm256_store_ps(acc[r] + 8,                                                                              \
                    _mm256_add_ps(_mm256_load_ps(acc[r] + 8),                                                \
                                  _mm256_mul_ps(_mm256_cvtepi32_ps(d##r##1), _mm256_mul_ps(s, sb1))));       \
  }
    SURE_SCALE(0) SURE_SCALE(1) SURE_SCALE(2) SURE_SCALE(3)
#undef SURE_SCALE
  }
  for (int r = 0; r < 4; ++r)
    for (int h = 0; h < 2; ++h) {
      float* t = tile + r * ldt + 8 * h;
      const __m256 v = _mm256_load_ps(acc[r] + 8 * h);
      _mm256_storeu_ps(t, accumulate ? _mm256_add_ps(_mm256_loadu_ps(t), v) : v);
    }
}

// The A micro-panel of q8_gemm_4x16__avx2 (4 rows): kernels/gemm/q8_pack_avx2.h.
void q8_pack_a_4__avx2(const float* x, int64_t ldx, int rows, int kvalid, int kc, int8_t* out) {
  q8_pack_a_avx2<4>(x, ldx, rows, kvalid, kc, out);
}

#undef SURE_ROWS_6
#undef SURE_ZERO
#undef SURE_STORE

}  // namespace sure::kernels::gemm_detail
