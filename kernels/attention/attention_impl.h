// The flash-attention task, templated on the vector wrapper S of kernels/math/simd.h (W = 16, 8 or 4 lanes)
// and the head dimension D. Included only by the attention variants' files (attention_<how>_<isa>.cpp).
//
// head_dim must be a multiple of W (the fast paths instantiate D = 32, 64, 96, 128, 256).
//
// One task = one head × up to kMaxQueriesPerTask (1024) queries, cut into groups of G = 2·W queries (two
// vectors); lane i of the group's vectors belongs to query i, so the online-softmax bookkeeping (running max
// m, running sum l, rescale alpha) is plain lane-wise vector code. Keys are processed in blocks of BK (96 at
// D = 64, 48 at 128):
//
//   gather  Kb[BK][D], Vb[BK][D]  fp32, from the segments (bf16 widened, q8 dequantised here: int8 times the
//           token's per-head scale), rows past the end zero-filled;
//           the next block's rows are prefetched (one head's rows are short pieces of long token strides, and
//           packing them also avoids the L1 set conflicts of 4 KB-strided rows). One gather serves all
//           groups.
//   per group, with Qt[D][G] = (scale·log2e·Q)ᵀ packed once per task (scores in base 2, softmax with exp2):
//     QK    St[j][i] = Σ_d Kb[j][d]·Qt[d][i]    micro-kernel NK keys × G queries = NK·2 accumulators; per d:
//                                               2 Qt vector loads + NK K broadcasts from L1
//     mask  St = −inf for keys past the end / masked (scalar loop, only on blocks that need it)
//     soft  m' = max(m, max_j St), alpha = 2^(m − m'), St = 2^(St − m'), l = l·alpha + Σ_j St
//     PV    O[r][:] = alpha[r]·O[r][:] + Σ_j St[j][r]·Vb[j][:]    micro-kernel R queries × (CP·W) dims,
//                                               rank-1 updates: CP V loads + R St broadcasts per key
//   final   out = O / l (0 when l == 0)
//
// The pair-dot shapes (kPairDot) replace the gather, QK and PV steps with products of their own, each in its
// variant's file (FlashShapeBf16Dot: attention_avx512bf16.cpp, FlashShapeMmla: attention_neonbf16.cpp,
// FlashShapeI16Dot for q8 K/V on AVX2: attention_i16dot_avx2.cpp, int8 rows widened to int16, Q and the
// probabilities rounded to int16; the int8 SDOT shape: attention_i8dot_neondot.cpp; FlashShapeI8Dot for
// q8 K/V on VNNI, the same numerics on vpdpbusd: attention_i8dot_avx512vnni.cpp, attention_i8dot_avx2vnni.cpp);
// the masking, the fp32 online softmax and the final division stay the ones here.
//
// St is BK × G floats (12 KB on AVX-512): the scores of one block for one group, never the full matrix.
// Every query's result depends only on D, the ISA and the key order, not on the task split or thread count.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <vector>

#include "kernels/attention/attention_kernels.h"
#include "kernels/check.h"
#include "kernels/math/simd.h"

namespace sure::kernels::vmath {
inline namespace SURE_VMATH_NS {

template <class S, int D>
struct FlashShape {
  static constexpr int W = S::W;
  static constexpr int GV = 2;                // vectors per query group
  static constexpr int G = GV * W;            // queries per group (one lane each)
  static constexpr int NK = W == 8 ? 6 : 12;  // keys per QK micro-tile (NK·GV accumulators)
  static constexpr int BK = D <= 64 ? 96 : D <= 128 ? 48 : 24;  // keys per block (multiple of NK)
  // PV: vectors per row in one column panel (D = panels·CP·W) and query rows per micro-tile (R·CP
  // accumulators). AVX-512: 4 × 4 (16 of 32 registers). AVX2: 6 × 2 = 12 of 16 registers, BLIS's 6 × 16
  // GEMM shape (2 V loads and 6 probability broadcasts per key; a 4-row tile takes the last rows of a group).
  // NEON (W = 4, 32 registers): QK 12 keys × 8 queries = 24 accumulators; PV 4 × 4 = 16 (D/4 is a multiple
  // of 4 at every fast head_dim).
  static constexpr int CP = W == 8             ? ((D / W) % 2 == 0 ? 2 : 1)
                            : (D / W) % 4 == 0 ? 4
                            : (D / W) % 3 == 0 ? 3
                            : (D / W) % 2 == 0 ? 2
                                               : 1;
  static constexpr int R = W == 8 ? 6 : 4;
  static constexpr bool kPrefetch = true;  // prefetch the next key block's K/V rows
  // A pair-dot shape (FlashShapeBf16Dot, FlashShapeMmla, FlashShapeI16Dot): Q packed by the shape's own
  // pack_q_row, kQWords uint32 per group, and the shape's own gather / qk / pv.
  static constexpr bool kPairDot = false;
  static constexpr int kQWords = D / 2 * G;
  static_assert(detail::kMaxQueriesPerTask % G == 0 && BK % NK == 0 && R <= G && D % (CP * W) == 0);
};

// st[k·G + i] = Σ_d kb[k·D + d]·qt[d·G + i] for k < NK, i < G = GV·W.
template <class S, int D, int NK, int GV>
inline void qk_tile(const float* qt, const float* kb, float* st) {
  using V = typename S::V;
  constexpr int W = S::W, G = GV * S::W;
  V acc[NK][GV];
#pragma GCC unroll 16
  for (int k = 0; k < NK; ++k)
#pragma GCC unroll 2
    for (int v = 0; v < GV; ++v) acc[k][v] = S::zero();
#pragma GCC unroll 2
  for (int d = 0; d < D; ++d) {
    V q[GV];
#pragma GCC unroll 2
    for (int v = 0; v < GV; ++v) q[v] = S::load(qt + d * G + v * W);
#pragma GCC unroll 16
    for (int k = 0; k < NK; ++k) {
      const V kv = S::set1(kb[k * D + d]);
#pragma GCC unroll 2
      for (int v = 0; v < GV; ++v) acc[k][v] = S::fma(kv, q[v], acc[k][v]);
    }
  }
#pragma GCC unroll 16
  for (int k = 0; k < NK; ++k)
#pragma GCC unroll 2
    for (int v = 0; v < GV; ++v) S::store(st + k * G + v * W, acc[k][v]);
}

// o[r][c0 .. c0 + CP·W) = alpha[r]·o[r][..] + Σ_{j < nkeys} st[j·G + r]·vb[j·D + c0 ..] for r < R.
template <class S, int D, int G, int R, int CP>
inline void pv_tile(const float* st, int nkeys, const float* vb, int c0, const float* alpha, float* o) {
  using V = typename S::V;
  constexpr int W = S::W;
  V acc[R][CP];
#pragma GCC unroll 8
  for (int r = 0; r < R; ++r) {
    const V al = S::set1(alpha[r]);
#pragma GCC unroll 4
    for (int c = 0; c < CP; ++c) acc[r][c] = S::mul(S::load(o + r * D + c0 + c * W), al);
  }
  for (int j = 0; j < nkeys; ++j) {
    V v[CP];
#pragma GCC unroll 4
    for (int c = 0; c < CP; ++c) v[c] = S::load(vb + j * D + c0 + c * W);
#pragma GCC unroll 8
    for (int r = 0; r < R; ++r) {
      const V p = S::set1(st[j * G + r]);
#pragma GCC unroll 4
      for (int c = 0; c < CP; ++c) acc[r][c] = S::fma(p, v[c], acc[r][c]);
    }
  }
#pragma GCC unroll 8
  for (int r = 0; r < R; ++r)
#pragma GCC unroll 4
    for (int c = 0; c < CP; ++c) S::store(o + r * D + c0 + c * W, acc[r][c]);
}

// The segment holding key j and the offset of key j's row in it, in elements (s walks the segments forward:
// call with increasing j).
inline const KvSegment& kv_segment(const AttentionArgs& a, const int64_t* key_start, int64_t j, int& s,
                                   int64_t* row) {
  while (key_start[s + 1] <= j) ++s;
  *row = (j - key_start[s]) * a.segments[s].ld_token;
  return a.segments[s];
}

// Key j's q8 K and V values of head h (head_dim int8 each) and their two scales.
struct KvQ8Row {
  const int8_t *k, *v;
  float sk, sv;
};
inline KvQ8Row kv_q8_row(const AttentionArgs& a, const int64_t* key_start, int64_t j, int h, int head_dim,
                         int& s) {
  int64_t row;
  const KvSegment& seg = kv_segment(a, key_start, j, s, &row);
  const int8_t *k = static_cast<const int8_t*>(seg.k) + row, *v = static_cast<const int8_t*>(seg.v) + row;
  const int64_t off = static_cast<int64_t>(h) * head_dim;
  return {k + off, v + off, kv_q8_scale(k, a.heads, head_dim, h), kv_q8_scale(v, a.heads, head_dim, h)};
}

// The int16-dot q8 shapes (attention_i16dot_*.cpp) share their quantiser, Q packing and K/V gather.
inline constexpr float kI16Max = 32767.0f;  // the int16 steps of Q and of the probabilities

// q[0..n) = round(x / s) with s = max|x| / 32767 (s = 0 and q = 0 when x is all zero); returns s.
inline float quantize_i16(const float* x, int n, int16_t* q) {
  float amax = 0.f;
  for (int i = 0; i < n; ++i) amax = std::max(amax, std::fabs(x[i]));
  const float inv = amax > 0.f ? kI16Max / amax : 0.f;
  for (int i = 0; i < n; ++i) q[i] = int16_t(std::clamp(std::nearbyint(x[i] * inv), -kI16Max, kI16Max));
  return amax / kI16Max;
}

// Query r's row rounded to int16 pairs into its group of G: pair p at group[p·G + r], the scale at
// group[D/2·G + r] (zeros for a null row).
template <int D, int G>
inline void pack_q_row_i16(const float* qrow, int r, uint32_t* group) {
  int16_t q16[D] = {};
  const float sq = qrow ? quantize_i16(qrow, D, q16) : 0.f;
  for (int p = 0; p < D / 2; ++p) {
    const uint32_t pair = uint16_t(q16[2 * p]) | uint32_t{uint16_t(q16[2 * p + 1])} << 16;
    std::memcpy(group + p * G + r, &pair, 4);  // no aliasing stores (the buffer is float)
  }
  std::memcpy(group + D / 2 * G + r, &sq, 4);
}

// Keys/values [j0, j0 + nb) of head h widened to int16 with their scales: K at kb[j·D + d], V
// pair-interleaved at vp[((j/2)·D + d)·2 + j%2]; keys nb .. npad (even) are zero with scale 0.
template <int D>
void gather_kv_i16(const AttentionArgs& a, const int64_t* key_start, int h, int64_t j0, int nb, int npad,
                   int16_t* kb, float* sk, int16_t* vp, float* sv) {
  std::memset(vp + (nb & ~1) * D, 0, sizeof(int16_t) * D * (npad - (nb & ~1)));
  int s = 0;
  for (int i = 0; i < nb; ++i) {
    const KvQ8Row q = kv_q8_row(a, key_start, j0 + i, h, D, s);
    sk[i] = q.sk;
    sv[i] = q.sv;
    int16_t* vd = vp + (i / 2) * 2 * D + (i & 1);
    for (int d = 0; d < D; ++d) {
      kb[i * D + d] = q.k[d];
      vd[2 * d] = q.v[d];
    }
  }
  std::memset(kb + nb * D, 0, sizeof(int16_t) * D * (npad - nb));
  for (int i = nb; i < npad; ++i) sk[i] = sv[i] = 0.f;
}

// The int16-dot q8 shape (kPairDot; attention_i16dot_*.cpp) over an ISA's products T: T::kG (the query
// group), T::kQK (keys per QK tile) and
//   T::qk<D>(q, kb16, sk, sq, qscale, npad, st)   st[j·G + i] = float(Σ_d
//   q16[i][d]·k16[j][d])·sq_i·qscale·sk_j T::pack_probs(st, npad, sv, pp, sp)           the probabilities
//   times sv, rounded to int16 pairs per row T::pv<D>(pp, npad, vp, alpha, sp, og)          og[r][:] =
//   alpha[r]·og[r][:] + float(Σ_j p16·v16)·sp[r]
// with the Q, K and V layouts of pack_q_row_i16 and gather_kv_i16.
template <class S, int D, class T>
struct FlashShapeI16Dot : FlashShape<S, D> {
  using B = FlashShape<S, D>;
  static constexpr int kG = T::kG;
  static_assert(B::G == kG && B::NK % T::kQK == 0 && D % 16 == 0 && B::BK <= 96, "the tiles and bounds");
  static constexpr bool kPairDot = true;
  static constexpr int kQWords = D / 2 * kG + kG;  // the pairs, then the query scales
  static constexpr int kScales = B::BK * D / 2;    // float offset of a block's scales in kb / vb

  static void pack_q_row(const float* qrow, int r, uint32_t* group) { pack_q_row_i16<D, kG>(qrow, r, group); }
  static void gather(const AttentionArgs& a, const int64_t* key_start, int h, int64_t j0, int nb, int npad,
                     float* kb, float* vb) {
    gather_kv_i16<D>(a, key_start, h, j0, nb, npad, reinterpret_cast<int16_t*>(kb), kb + kScales,
                     reinterpret_cast<int16_t*>(vb), vb + kScales);
  }
  static void qk(const uint32_t* qt16, const float* kb, int npad, float* st, float qscale) {
    T::template qk<D>(qt16, reinterpret_cast<const int16_t*>(kb), kb + kScales,
                      reinterpret_cast<const float*>(qt16 + D / 2 * kG), qscale, npad, st);
  }
  static void pv(const float* st, int npad, const float* vb, const float* alpha, float* og, uint32_t* pp) {
    float sp[kG];
    T::pack_probs(st, npad, vb + kScales, pp, sp);
    T::template pv<D>(pp, npad, reinterpret_cast<const uint32_t*>(vb), alpha, sp, og);
  }
};

// The int8-dot q8 shapes on VNNI (attention_i8dot_avx512vnni.cpp, attention_i8dot_avx2vnni.cpp) share their
// numerics (those of attention_i8dot_neondot.cpp), Q packing and K/V gather. Layouts (bytes; G the query
// group, BK keys per block):
//   Q (per group)  u8 at (c·G + i)·4 + b: q8[i][4c + b] + 128; then sq_i (fp32) at word D/4·G + i
//   K (per block)  s8 at j·D + d: k8[j][d]; sk_j (fp32) at float offset BK·D/4, then −128·Σ_d k8[j][d]
//                  (int32, BK of them: the +128 of Q taken back)
//   V (per block)  s8 at (q·D + d)·4 + k: v8[4q + k][d]; sv_j (fp32) at float offset BK·D/4
//   P (per group)  u8 at (q·G + r)·4 + k: u8[4q + k][r]; sp_r on the stack

// Query r's row rounded to int8 with the KV cache's quantiser and made unsigned into its group of G (u8 128 and
// scale 0 for a null row).
template <int D, int G>
inline void pack_q_row_u8(const float* qrow, int r, uint32_t* group) {
  int8_t q8[D] = {};
  const float sq = qrow ? quantize_q8(qrow, D, q8) : 0.f;
  uint8_t* bytes = reinterpret_cast<uint8_t*>(group);
  for (int d = 0; d < D; ++d) bytes[((d / 4) * G + r) * 4 + d % 4] = uint8_t(q8[d] ^ 0x80);
  std::memcpy(group + D / 4 * G + r, &sq, 4);  // no aliasing stores (the buffer is float)
}

// Keys/values [j0, j0 + nb) of head h into the K and V layouts with their scales and K's corrections; keys
// nb .. npad are zero with scale 0, and so are V's up to the next multiple of 4.
template <int D>
void gather_kv_i8(const AttentionArgs& a, const int64_t* key_start, int h, int64_t j0, int nb, int npad,
                  int8_t* kb, float* sk, int32_t* kcorr, int8_t* vt, float* sv) {
  std::memset(vt + (nb & ~3) * D, 0, D * (((npad + 3) & ~3) - (nb & ~3)));
  int s = 0;
  for (int i = 0; i < nb; ++i) {
    const KvQ8Row q = kv_q8_row(a, key_start, j0 + i, h, D, s);
    sk[i] = q.sk;
    sv[i] = q.sv;
    std::memcpy(kb + i * D, q.k, D);
    int32_t sum = 0;
    for (int d = 0; d < D; ++d) sum += q.k[d];
    kcorr[i] = -128 * sum;
    int8_t* vd = vt + (i / 4) * 4 * D + i % 4;
    for (int d = 0; d < D; ++d) vd[4 * d] = q.v[d];
  }
  std::memset(kb + nb * D, 0, D * (npad - nb));
  for (int i = nb; i < npad; ++i) {
    sk[i] = sv[i] = 0.f;
    kcorr[i] = 0;
  }
}

// The int8-dot q8 shape on VNNI (kPairDot) over an ISA's products T: T::kG (the query group), T::kQK (keys
// per QK tile) and
//   T::qk<D>(q, kb, sk, kcorr, sq, qscale, npad, st)
//       st[j·G + i] = float(Σ_d q8[i][d]·k8[j][d]) · sq_i·qscale·sk_j
//   T::pack_probs(st, npad, sv, pp, sp)
//       the probabilities times sv rounded to u8 per row, sp_r the row's step (0 past npad, up to a multiple
//       of 4)
//   T::pv<D>(pp, npad, vt, alpha, sp, og)
//       og[r][:] = alpha[r]·og[r][:] + float(Σ_j u8[j][r]·v8[j][:]) · sp[r]
// with the layouts above.
template <class S, int D, class T>
struct FlashShapeI8Dot : FlashShape<S, D> {
  using B = FlashShape<S, D>;
  static constexpr int kG = T::kG;
  static_assert(B::G == kG && B::NK % T::kQK == 0 && B::BK % 4 == 0 && B::BK <= 96, "the tiles and bounds");
  static constexpr bool kPairDot = true;
  static constexpr int kQWords = D / 4 * kG + kG;  // the u8 values, then the query scales
  static constexpr int kScales = B::BK * D / 4;    // float offset of a block's scales in kb / vb

  static void pack_q_row(const float* qrow, int r, uint32_t* group) { pack_q_row_u8<D, kG>(qrow, r, group); }
  static void gather(const AttentionArgs& a, const int64_t* key_start, int h, int64_t j0, int nb, int npad,
                     float* kb, float* vb) {
    gather_kv_i8<D>(a, key_start, h, j0, nb, npad, reinterpret_cast<int8_t*>(kb), kb + kScales,
                    reinterpret_cast<int32_t*>(kb + kScales + B::BK), reinterpret_cast<int8_t*>(vb),
                    vb + kScales);
  }
  static void qk(const uint32_t* q, const float* kb, int npad, float* st, float qscale) {
    T::template qk<D>(reinterpret_cast<const uint8_t*>(q), reinterpret_cast<const int8_t*>(kb), kb + kScales,
                      reinterpret_cast<const int32_t*>(kb + kScales + B::BK),
                      reinterpret_cast<const float*>(q + D / 4 * kG), qscale, npad, st);
  }
  static void pv(const float* st, int npad, const float* vb, const float* alpha, float* og, uint32_t* pp) {
    float sp[kG];
    uint8_t* p8 = reinterpret_cast<uint8_t*>(pp);
    T::pack_probs(st, npad, vb + kScales, p8, sp);
    T::template pv<D>(p8, npad, reinterpret_cast<const int8_t*>(vb), alpha, sp, og);
  }
};

// Prefetches (towards L2) the K/V rows of keys [j0, j0 + nb) of head h: the rows of one head are short pieces
// of long token strides, which the hardware prefetchers do not follow well.
template <int D>
inline void prefetch_kv(const AttentionArgs& a, const int64_t* key_start, int h, int64_t j0, int nb) {
  const int64_t elem = a.kv_type == KvType::f32 ? 4 : a.kv_type == KvType::bf16 ? 2 : 1;
  int s = 0;
  for (int i = 0; i < nb; ++i) {
    const int64_t j = j0 + i;
    int64_t row;
    const KvSegment& seg = kv_segment(a, key_start, j, s, &row);
    const int64_t off = (row + static_cast<int64_t>(h) * D) * elem;  // q8: values
    for (int64_t b = 0; b < D * elem; b += 64) {
      __builtin_prefetch(static_cast<const char*>(seg.k) + off + b, 0, 2);  // prefetcht1 / prfm pldl2keep
      __builtin_prefetch(static_cast<const char*>(seg.v) + off + b, 0, 2);
    }
  }
}

// A pair-dot shape (kPairDot) gives flash_task its layouts and products, each in the file of its variant
// (AVX512-BF16: attention_avx512bf16.cpp; NEON BF16: attention_neonbf16.cpp; int16 for q8 K/V on AVX2:
// attention_i16dot_avx2.cpp; int8 for q8 K/V on FEAT_DotProd: attention_i8dot_neondot.cpp; int8 on VNNI:
// attention_i8dot_avx512vnni.cpp, attention_i8dot_avx2vnni.cpp):
//   pack_q_row       query r's row into its group's packed Q (kQWords uint32; zeros for a null row past q1)
//   gather           the block's K and V rows from the segments into kb, vb (bf16, the shape's layouts)
//   qk               st[j·G + i] = qscale·(Q·Kᵀ) for the npad keys of the block, one group
//   pv               og[r][:] = alpha[r]·og[r][:] + Σ_j st[j·G + r]·V[j][:] (st rounded to bf16 in pp)
//
// The bf16 shapes pack Q alike, each at its own position of a pair: query r's dims 2p, 2p+1 rounded to bf16
// (element 2p in the low half) at group[index(p, r)], zero when qrow is null.
template <int D, int (*index)(int p, int r)>
inline void pack_q_row_bf16(const float* qrow, int r, uint32_t* group) {
  for (int p = 0; p < D / 2; ++p) {
    const uint32_t pair = qrow ? f32_to_bf16(qrow[2 * p]) | uint32_t{f32_to_bf16(qrow[2 * p + 1])} << 16 : 0u;
    std::memcpy(group + index(p, r), &pair, 4);  // no aliasing stores (the buffer is float)
  }
}

// Copies keys/values [j0, j0 + nb) of head h into kb/vb (fp32, row stride D); rows nb .. npad are zeroed.
template <int D>
inline void gather_kv(const AttentionArgs& a, const int64_t* key_start, int h, int64_t j0, int nb, int npad,
                      float* kb, float* vb) {
  int s = 0;
  for (int i = 0; i < nb; ++i) {
    const int64_t j = j0 + i;
    int64_t row;
    const KvSegment& seg = kv_segment(a, key_start, j, s, &row);
    const int64_t off = row + static_cast<int64_t>(h) * D;
    if (a.kv_type == KvType::f32) {
      std::memcpy(kb + i * D, static_cast<const float*>(seg.k) + off, D * sizeof(float));
      std::memcpy(vb + i * D, static_cast<const float*>(seg.v) + off, D * sizeof(float));
    } else if (a.kv_type == KvType::bf16) {
      const uint16_t* k16 = static_cast<const uint16_t*>(seg.k) + off;
      const uint16_t* v16 = static_cast<const uint16_t*>(seg.v) + off;
      for (int d = 0; d < D; ++d) {
        kb[i * D + d] = bf16_to_f32(k16[d]);
        vb[i * D + d] = bf16_to_f32(v16[d]);
      }
    } else {  // q8: the head's int8 values times its scale (the row's scales follow its values)
      const int8_t* krow = static_cast<const int8_t*>(seg.k) + row;
      const int8_t* vrow = static_cast<const int8_t*>(seg.v) + row;
      const float ks = kv_q8_scale(krow, a.heads, D, h), vs = kv_q8_scale(vrow, a.heads, D, h);
      for (int d = 0; d < D; ++d) {
        kb[i * D + d] = float(krow[h * D + d]) * ks;
        vb[i * D + d] = float(vrow[h * D + d]) * vs;
      }
    }
  }
  std::memset(kb + nb * D, 0, sizeof(float) * D * (npad - nb));
  std::memset(vb + nb * D, 0, sizeof(float) * D * (npad - nb));
}

// Packs (scale·log2(e)·Q)ᵀ per group into qt[ng][D][G], so scores come out in base 2 and the softmax uses
// exp2; lanes past q1 are zero. (Pair-dot: Q itself packed by Sh::pack_q_row, Sh::kQWords uint32 per group;
// the scale is applied to the scores.)
template <int D, class Sh>
void pack_q(const AttentionArgs& a, int h, int64_t q0, int64_t q1, int ng, float qscale, float* qt) {
  constexpr int G = Sh::G;
  uint32_t* qt16 = reinterpret_cast<uint32_t*>(qt);
  for (int g = 0; g < ng; ++g)
    for (int r = 0; r < G; ++r) {
      const int64_t q = q0 + g * G + r;
      const float* qrow = a.q + q * a.q_ld + static_cast<int64_t>(h) * D;
      if constexpr (Sh::kPairDot) {
        Sh::pack_q_row(q < q1 ? qrow : nullptr, r, qt16 + g * Sh::kQWords);
      } else {
        for (int d = 0; d < D; ++d) qt[(g * D + d) * G + r] = q < q1 ? qrow[d] * qscale : 0.0f;
      }
    }
}

// Scores of keys [j0 + nb, j0 + npad) (padding) and of masked keys of queries [qg, min(qg + G, q1)) := −inf;
// `partial`: the block crosses some query's block-causal limit or the mask is dense.
template <int G>
void mask_block(const AttentionMask* mask, int64_t nk, int64_t qg, int64_t q1, int64_t j0, int nb, int npad,
                bool partial, float* st) {
  constexpr float kNegInf = -std::numeric_limits<float>::infinity();
  for (int j = nb; j < npad; ++j)
    for (int r = 0; r < G; ++r) st[j * G + r] = kNegInf;
  if (!partial) return;
  const bool dense = mask && mask->dense;
  for (int r = 0; r < G; ++r) {
    const int64_t q = qg + r;
    if (q >= q1) continue;
    const int64_t lim = detail::key_limit(mask, q, nk);
    for (int j = 0; j < nb; ++j) {
      const int64_t key = j0 + j;
      if (key >= lim || (dense && !mask->dense[q * mask->ld + key])) st[j * G + r] = kNegInf;
    }
  }
}

// Online softmax update of one group over a block's npad scores st[j·G + i], lane-wise, one vector of W
// queries at a time: m' = max(m, max_j st), alpha = 2^(m − m'), st = 2^(st − m'), l = l·alpha + Σ_j st.
// Inlined into flash_task, as it was written there (GCC 12 outlined it and then warned, falsely, about the
// _mm512_undefined_ps of its AVX-512 intrinsics).
template <class S, int G>
[[gnu::always_inline]] inline void softmax_update(float* st, int npad, float* m, float* l, float* alpha) {
  using V = typename S::V;
  constexpr int W = S::W;
  for (int v = 0; v < G / W; ++v) {
    float* sv = st + v * W;
    const V mo = S::load(m + v * W);
    V mx0 = mo, mx1 = mo;
    int j = 0;
    for (; j + 2 <= npad; j += 2) {
      mx0 = S::max(mx0, S::load(sv + j * G));
      mx1 = S::max(mx1, S::load(sv + (j + 1) * G));
    }
    for (; j < npad; ++j) mx0 = S::max(mx0, S::load(sv + j * G));
    const V mx = S::max(mx0, mx1);
    // A lane that has seen no key yet keeps mx = −inf; subtracting −FLT_MAX instead gives exp(−inf) = 0.
    const V mu = S::max(mx, S::set1(-std::numeric_limits<float>::max()));
    const V al = S::exp2(S::sub(mo, mu));
    V sum0 = S::zero(), sum1 = S::zero();
    for (j = 0; j + 2 <= npad; j += 2) {
      const V p0 = S::exp2(S::sub(S::load(sv + j * G), mu));
      const V p1 = S::exp2(S::sub(S::load(sv + (j + 1) * G), mu));
      S::store(sv + j * G, p0);
      S::store(sv + (j + 1) * G, p1);
      sum0 = S::add(sum0, p0);
      sum1 = S::add(sum1, p1);
    }
    for (; j < npad; ++j) {
      const V p0 = S::exp2(S::sub(S::load(sv + j * G), mu));
      S::store(sv + j * G, p0);
      sum0 = S::add(sum0, p0);
    }
    S::store(l + v * W, S::fma(S::load(l + v * W), al, S::add(sum0, sum1)));
    S::store(m + v * W, mx);
    S::store(alpha + v * W, al);
  }
}

// og[r][:] = alpha[r]·og[r][:] + Σ_j st[j·G + r]·vb[j][:] for the G rows of one group (fp32).
template <class S, int D, class Sh>
void pv_group(const float* st, int npad, const float* vb, const float* alpha, float* og) {
  constexpr int W = Sh::W, G = Sh::G, R = Sh::R, CP = Sh::CP;
  for (int r = 0; r + R <= G; r += R)
    for (int c0 = 0; c0 < D; c0 += CP * W)
      pv_tile<S, D, G, R, CP>(st + r, npad, vb, c0, alpha + r, og + r * D);
  if constexpr (G % R != 0) {  // the last rows of the group
    constexpr int RT = G % R, r = G - RT;
    for (int c0 = 0; c0 < D; c0 += CP * W)
      pv_tile<S, D, G, RT, CP>(st + r, npad, vb, c0, alpha + r, og + r * D);
  }
}

template <class S, int D, class Sh = FlashShape<S, D>>
void flash_task(const AttentionArgs& a, const int64_t* key_start, int h, int64_t q0, int64_t q1) {
  constexpr int W = Sh::W, G = Sh::G, BK = Sh::BK, NK = Sh::NK;
  constexpr int QT = detail::kMaxQueriesPerTask;
  const int64_t nk = key_start[a.nseg];
  const int nqt = static_cast<int>(q1 - q0);
  const int ng = (nqt + G - 1) / G;

  thread_local std::vector<float> buf;
  const size_t need = static_cast<size_t>(2 * BK * D + 2 * ng * G * D + BK * G + 2 * QT + G + BK * G / 2);
  if (buf.size() < need) buf.resize(need);
  float* kb = buf.data();
  float* vb = kb + BK * D;
  float* qt = vb + BK * D;     // [ng][D][G]
  float* o = qt + ng * D * G;  // [ng*G][D]
  float* st = o + ng * G * D;  // [BK][G]
  float* m = st + BK * G;      // [QT] running max
  float* l = m + QT;           // [QT] running sum
  float* alpha = l + QT;       // [G]
  // Pair-dot: the probabilities of one group in 16-bit pairs, BK·G/2 uint32.
  uint32_t* pp = reinterpret_cast<uint32_t*>(alpha + G);

  const float qscale = a.scale * coef::kLog2e;
  pack_q<D, Sh>(a, h, q0, q1, ng, qscale, qt);
  std::memset(o, 0, sizeof(float) * ng * G * D);
  std::fill(m, m + ng * G, -std::numeric_limits<float>::infinity());
  std::fill(l, l + ng * G, 0.0f);

  const AttentionMask* mask = a.mask;
  const bool dense = mask && mask->dense;
  // Block-causal limits are non-decreasing in q: a group needs keys below the limit of its last query, and
  // needs no masking below the limit of its first.
  int64_t glim[QT / G], gmin[QT / G];
  for (int g = 0; g < ng; ++g) {
    const int64_t first = q0 + g * G, last = std::min<int64_t>(q1, first + G) - 1;
    glim[g] = detail::key_limit(mask, last, nk);
    gmin[g] = detail::key_limit(mask, first, nk);
  }
  const int64_t task_lim = glim[ng - 1];

  for (int64_t j0 = 0; j0 < task_lim; j0 += BK) {
    const int nb = static_cast<int>(std::min<int64_t>(BK, task_lim - j0));
    const int npad = (nb + NK - 1) / NK * NK;
    if constexpr (Sh::kPairDot)
      Sh::gather(a, key_start, h, j0, nb, npad, kb, vb);
    else
      gather_kv<D>(a, key_start, h, j0, nb, npad, kb, vb);
    if (Sh::kPrefetch && j0 + BK < task_lim)
      prefetch_kv<D>(a, key_start, h, j0 + BK, static_cast<int>(std::min<int64_t>(BK, task_lim - j0 - BK)));
    for (int g = 0; g < ng; ++g) {
      if (j0 >= glim[g]) continue;  // no query of the group sees this block
      if constexpr (Sh::kPairDot) {
        Sh::qk(reinterpret_cast<const uint32_t*>(qt) + g * Sh::kQWords, kb, npad, st, qscale);
      } else {
        for (int j = 0; j < npad; j += NK) qk_tile<S, D, NK, Sh::GV>(qt + g * D * G, kb + j * D, st + j * G);
      }
      mask_block<G>(mask, nk, q0 + g * G, q1, j0, nb, npad, j0 + nb > gmin[g] || dense, st);
      softmax_update<S, G>(st, npad, m + g * G, l + g * G, alpha);
      if constexpr (Sh::kPairDot)
        Sh::pv(st, npad, vb, alpha, o + g * G * D, pp);
      else
        pv_group<S, D, Sh>(st, npad, vb, alpha, o + g * G * D);
    }
  }

  for (int i = 0; i < nqt; ++i) {
    float* dst = a.out + (q0 + i) * a.out_ld + static_cast<int64_t>(h) * D;
    const float li = l[i];
    const float inv = li > 0.0f ? 1.0f / li : 0.0f;
    const float* src = o + i * D;
    for (int d = 0; d < D; d += W) S::store(dst + d, S::mul(S::load(src + d), S::set1(inv)));
  }
}

// The flash task (shape Shape<S, D>) at the head sizes the variants are built for (the dispatcher checks
// head_dim first, so another size here is a caller's bug). Each file of one SURE_VMATH_NS names its Shape
// apart: the instantiation is a weak symbol that names Shape by its name alone, also when Shape is an alias
// in an unnamed namespace, so two files' Shapes of one name would merge into one.
template <class S, template <class, int> class Shape = FlashShape>
void flash_task_any_dim(const AttentionArgs& a, const int64_t* key_start, int head, int64_t q0, int64_t q1,
                        const char* variant) {
  switch (a.head_dim) {
    case 32:
      return flash_task<S, 32, Shape<S, 32>>(a, key_start, head, q0, q1);
    case 64:
      return flash_task<S, 64, Shape<S, 64>>(a, key_start, head, q0, q1);
    case 96:
      return flash_task<S, 96, Shape<S, 96>>(a, key_start, head, q0, q1);
    case 128:
      return flash_task<S, 128, Shape<S, 128>>(a, key_start, head, q0, q1);
    case 256:
      return flash_task<S, 256, Shape<S, 256>>(a, key_start, head, q0, q1);
    default:
      precondition_failed("attention",
                          std::string(variant) + " called with head_dim " + std::to_string(a.head_dim));
  }
}

}  // namespace SURE_VMATH_NS
}  // namespace sure::kernels::vmath
