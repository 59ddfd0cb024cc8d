// AVX512-BF16 variant (AttentionArgs::bf16_dot with bf16 K/V): Q is rounded to bf16 once per task and QKᵀ
// runs on vdpbf16ps, two dims per instruction, straight from the bf16 key rows. PV runs on vdpbf16ps too, two
// keys per instruction: the probabilities are rounded to bf16 pairs (as FlashAttention does before its PV
// product; the running sums stay fp32) and the value rows are gathered pair-interleaved.
#include <cstring>

#include "kernels/attention/attention_impl.h"
#include "kernels/math/x86_simd.h"

namespace sure::kernels::detail {
namespace {

using vmath::kv_segment;

// st[k·G + i] = qscale·Σ_p dot2(kb16[k·D + 2p .. 2p+1], qt16[p·G + i]) for k < NK; qt16 holds bf16 pairs
// (element 2p in the low half).
template <class S, int D, int NK, int GV>
inline void qk_tile_bf16(const uint32_t* qt16, const uint16_t* kb16, float* st, float qscale) {
  constexpr int W = 16, G = GV * 16;
  __m512 acc[NK][GV];
#pragma GCC unroll 16
  for (int k = 0; k < NK; ++k)
#pragma GCC unroll 2
    for (int v = 0; v < GV; ++v) acc[k][v] = _mm512_setzero_ps();
#pragma GCC unroll 2
  for (int p = 0; p < D / 2; ++p) {
    __m512bh q[GV];
#pragma GCC unroll 2
    for (int v = 0; v < GV; ++v) q[v] = (__m512bh)_mm512_loadu_si512(qt16 + p * G + v * W);
#pragma GCC unroll 16
    for (int k = 0; k < NK; ++k) {
      uint32_t pair;
      std::memcpy(&pair, kb16 + k * D + 2 * p, 4);
      const __m512bh kv = (__m512bh)_mm512_set1_epi32(static_cast<int>(pair));
#pragma GCC unroll 2
      for (int v = 0; v < GV; ++v) acc[k][v] = _mm512_dpbf16_ps(acc[k][v], q[v], kv);
    }
  }
  const __m512 sc = _mm512_set1_ps(qscale);
#pragma GCC unroll 16
  for (int k = 0; k < NK; ++k)
#pragma GCC unroll 2
    for (int v = 0; v < GV; ++v) _mm512_storeu_ps(st + k * G + v * W, _mm512_mul_ps(acc[k][v], sc));
}

// pp[q·G + i] = bf16(st[2q·G + i]) | bf16(st[(2q+1)·G + i]) << 16 for q < npairs, i < G.
template <int G>
inline void pair_probs_bf16(const float* st, int npairs, uint32_t* pp) {
  for (int q = 0; q < npairs; ++q)
#pragma GCC unroll 2
    for (int v = 0; v < G / 16; ++v) {
      const __m256i lo = (__m256i)_mm512_cvtneps_pbh(_mm512_loadu_ps(st + 2 * q * G + v * 16));
      const __m256i hi = (__m256i)_mm512_cvtneps_pbh(_mm512_loadu_ps(st + (2 * q + 1) * G + v * 16));
      _mm512_storeu_si512(
          pp + q * G + v * 16,
          _mm512_or_si512(_mm512_cvtepu16_epi32(lo), _mm512_slli_epi32(_mm512_cvtepu16_epi32(hi), 16)));
    }
}

// o[r][c0 .. c0 + CP·16) = alpha[r]·o[r][..] + Σ_{q < npairs} dot2(pp[q·G + r], vp[q·D + c0 ..]) for r < R;
// vp holds the value rows 2q, 2q+1 interleaved per dim (element 2d = row 2q).
template <int D, int G, int R, int CP>
inline void pv_tile_bf16(const uint32_t* pp, int npairs, const uint32_t* vp, int c0, const float* alpha,
                         float* o) {
  __m512 acc[R][CP];
#pragma GCC unroll 8
  for (int r = 0; r < R; ++r) {
    const __m512 al = _mm512_set1_ps(alpha[r]);
#pragma GCC unroll 4
    for (int c = 0; c < CP; ++c) acc[r][c] = _mm512_mul_ps(_mm512_loadu_ps(o + r * D + c0 + c * 16), al);
  }
  for (int q = 0; q < npairs; ++q) {
    __m512bh v[CP];
#pragma GCC unroll 4
    for (int c = 0; c < CP; ++c) v[c] = (__m512bh)_mm512_loadu_si512(vp + q * D + c0 + c * 16);
#pragma GCC unroll 8
    for (int r = 0; r < R; ++r) {
      const __m512bh p = (__m512bh)_mm512_set1_epi32(static_cast<int>(pp[q * G + r]));
#pragma GCC unroll 4
      for (int c = 0; c < CP; ++c) acc[r][c] = _mm512_dpbf16_ps(acc[r][c], p, v[c]);
    }
  }
#pragma GCC unroll 8
  for (int r = 0; r < R; ++r)
#pragma GCC unroll 4
    for (int c = 0; c < CP; ++c) _mm512_storeu_ps(o + r * D + c0 + c * 16, acc[r][c]);
}
// Copies bf16 key rows [j0, j0 + nb) of head h into kb16 (row stride D) and widens the value rows into vb;
// rows nb .. npad (even) are zeroed. The value rows go pair-interleaved into vp16: row i, dim d at
// ((i / 2)·D + d)·2 + i % 2.
template <int D>
inline void gather_kv_bf16dot(const AttentionArgs& a, const int64_t* key_start, int h, int64_t j0, int nb,
                              int npad, uint16_t* kb16, uint16_t* vp16) {
  std::memset(vp16 + (nb & ~1) * D, 0, sizeof(uint16_t) * D * (npad - (nb & ~1)));
  int s = 0;
  for (int i = 0; i < nb; ++i) {
    const int64_t j = j0 + i;
    int64_t row;
    const KvSegment& seg = kv_segment(a, key_start, j, s, &row);
    const int64_t off = row + static_cast<int64_t>(h) * D;
    std::memcpy(kb16 + i * D, static_cast<const uint16_t*>(seg.k) + off, D * sizeof(uint16_t));
    const uint16_t* v16 = static_cast<const uint16_t*>(seg.v) + off;
    uint16_t* dst = vp16 + (i / 2) * 2 * D + (i & 1);
    for (int d = 0; d < D; ++d) dst[2 * d] = v16[d];
  }
  std::memset(kb16 + nb * D, 0, sizeof(uint16_t) * D * (npad - nb));
}

template <class S, int D>
struct FlashShapeBf16Dot : vmath::FlashShape<S, D> {
  using B = vmath::FlashShape<S, D>;
  static constexpr bool kPairDot = true;
  static int q16_index(int p, int r) { return p * B::G + r; }
  static void pack_q_row(const float* qrow, int r, uint32_t* group) {
    vmath::pack_q_row_bf16<D, q16_index>(qrow, r, group);
  }
  static void gather(const AttentionArgs& a, const int64_t* key_start, int h, int64_t j0, int nb, int npad,
                     float* kb, float* vb) {
    gather_kv_bf16dot<D>(a, key_start, h, j0, nb, npad, reinterpret_cast<uint16_t*>(kb),
                         reinterpret_cast<uint16_t*>(vb));
  }
  static void qk(const uint32_t* qt16, const float* kb, int npad, float* st, float qscale) {
    const uint16_t* kb16 = reinterpret_cast<const uint16_t*>(kb);
    for (int j = 0; j < npad; j += B::NK)
      qk_tile_bf16<S, D, B::NK, B::GV>(qt16, kb16 + j * D, st + j * B::G, qscale);
  }
  static void pv(const float* st, int npad, const float* vb, const float* alpha, float* og, uint32_t* pp) {
    static_assert(B::NK % 2 == 0, "key pairs: npad must be even");
    constexpr int G = B::G, R = B::R, CP = B::CP;
    pair_probs_bf16<G>(st, npad / 2, pp);
    const uint32_t* vp = reinterpret_cast<const uint32_t*>(vb);
    for (int r = 0; r < G; r += R)
      for (int c0 = 0; c0 < D; c0 += CP * B::W)
        pv_tile_bf16<D, G, R, CP>(pp + r, npad / 2, vp, c0, alpha + r, og + r * D);
  }
};

}  // namespace

void attention_task__avx512bf16(const AttentionArgs& a, const int64_t* key_start, int head, int64_t q0,
                                int64_t q1) {
  using S = vmath::F32x16;
  if (a.head_dim == 64)
    vmath::flash_task<S, 64, FlashShapeBf16Dot<S, 64>>(a, key_start, head, q0, q1);
  else
    vmath::flash_task<S, 128, FlashShapeBf16Dot<S, 128>>(a, key_start, head, q0, q1);
}

}  // namespace sure::kernels::detail
