// FEAT_BF16 flash attention (AttentionArgs::bf16_dot with bf16 K/V, head_dim 64 / 128): the NEON
// counterpart of attention_avx512bf16.cpp, on BFMMLA for both products. The shared flash_task
// (attention_impl.h) runs the blocks, the masking and the fp32 online softmax; this file gives it its layouts
// and products (the kPairDot hooks).
//
//   BFMMLA acc.4s, a.8h, b.8h:  acc[i][j] += Σ_{k<4} a[i][k]·b[j][k]   (2×2 fp32 tile, rows of 4 bf16)
//
// QKᵀ: a = 2 keys × 4 dims, b = 2 queries × 4 dims, acc = scores of 2 keys × 2 queries. Tile 12 keys × 8
//      queries (the group) = 6 × 4 accumulators; per 4 dims: 6 key loads + 4 query loads, 24 BFMMLA.
// PV:  a = 2 queries × 4 keys (the probabilities, rounded to bf16 as on x86), b = 2 dims × 4 keys (V
//      transposed at gather time), acc = out of 2 queries × 2 dims. Tile 8 queries × 8 dims = 4 × 4
//      accumulators; per 4 keys: 4 probability loads + 4 value loads, 16 BFMMLA. The fp32 out rows are
//      rearranged into 2×2 tiles in registers at the start and back at the end.
//
// Layouts, one 8-bf16 chunk per q-register:
//   Q (per group)  chunk (c, qp) at (c·4 + qp)·8:            queries 2qp, 2qp+1 × dims 4c .. 4c+3
//   K (per block)  chunk (kp, c) at kp·2D + c·8:             keys 2kp, 2kp+1 × dims 4c .. 4c+3
//   V (per block)  chunk (kq, dp) at kq·4D + dp·8:           dims 2dp, 2dp+1 × keys 4kq .. 4kq+3
//   P (per group)  chunk (kq, qp) at (kq·4 + qp)·8:          queries 2qp, 2qp+1 × keys 4kq .. 4kq+3
// BFMMLA rounds like BFDOT (FEAT_BF16 without EBF16: its own intermediate rounding, denormals flushed), so
// the bits differ from x86's; the test holds both to the same bound against the reference.
#include <arm_neon.h>

#include "kernels/attention/attention_impl.h"

namespace sure::kernels::detail {
namespace {

using vmath::F32x4;
using vmath::kv_segment;

inline bfloat16x8_t load_bf16x8(const void* p) {
  return vreinterpretq_bf16_u16(vld1q_u16(static_cast<const uint16_t*>(p)));
}
// [a0, a1, b0, b1] and [a2, a3, b2, b3]: rows of 2×2 tiles <-> pairs of 4-float rows.
inline float32x4_t lo2(float32x4_t a, float32x4_t b) {
  return vreinterpretq_f32_f64(vzip1q_f64(vreinterpretq_f64_f32(a), vreinterpretq_f64_f32(b)));
}
inline float32x4_t hi2(float32x4_t a, float32x4_t b) {
  return vreinterpretq_f32_f64(vzip2q_f64(vreinterpretq_f64_f32(a), vreinterpretq_f64_f32(b)));
}

// st[k·8 + i] = qscale·Σ_d K[k][d]·Q[i][d] for the 12 keys at kp (K layout) and the group's 8 queries at q.
// 24 accumulators + 4 query registers leave 4 for the keys: GCC 12's pre-allocation scheduling hoists the six
// key loads and then spills two accumulators in the loop, so this function is compiled without that pass
// (and not inlined, which the different options would forbid anyway): one key register, no spill.
template <int D>
[[gnu::noinline, gnu::optimize("no-schedule-insns")]] void qk_tile_mmla(const uint16_t* q, const uint16_t* kp,
                                                                        float* st, float qscale) {
  float32x4_t acc[6][4];
#pragma GCC unroll 6
  for (int k = 0; k < 6; ++k)
#pragma GCC unroll 4
    for (int j = 0; j < 4; ++j) acc[k][j] = vdupq_n_f32(0.0f);
#pragma GCC unroll 2
  for (int c = 0; c < D / 4; ++c) {
    bfloat16x8_t qv[4];
#pragma GCC unroll 4
    for (int j = 0; j < 4; ++j) qv[j] = load_bf16x8(q + (c * 4 + j) * 8);
#pragma GCC unroll 6
    for (int k = 0; k < 6; ++k) {
      const bfloat16x8_t kv = load_bf16x8(kp + k * 2 * D + c * 8);
#pragma GCC unroll 4
      for (int j = 0; j < 4; ++j) acc[k][j] = vbfmmlaq_f32(acc[k][j], kv, qv[j]);
    }
  }
#pragma GCC unroll 6
  for (int k = 0; k < 6; ++k) {
    float* row = st + 2 * k * 8;
    vst1q_f32(row, vmulq_n_f32(lo2(acc[k][0], acc[k][1]), qscale));
    vst1q_f32(row + 4, vmulq_n_f32(lo2(acc[k][2], acc[k][3]), qscale));
    vst1q_f32(row + 8, vmulq_n_f32(hi2(acc[k][0], acc[k][1]), qscale));
    vst1q_f32(row + 12, vmulq_n_f32(hi2(acc[k][2], acc[k][3]), qscale));
  }
}

// The probabilities st[k·8 + i] of keys [4kq, 4kq + 4) transposed and rounded to bf16 into the P layout.
void pack_probs_mmla(const float* st, int nquads, uint16_t* pt) {
  for (int kq = 0; kq < nquads; ++kq)
    for (int half = 0; half < 2; ++half) {
      const float* s = st + kq * 4 * 8 + half * 4;
      const float32x4_t r0 = vld1q_f32(s), r1 = vld1q_f32(s + 8), r2 = vld1q_f32(s + 16),
                        r3 = vld1q_f32(s + 24);
      const float32x4_t t0 = vtrn1q_f32(r0, r1), t1 = vtrn2q_f32(r0, r1), t2 = vtrn1q_f32(r2, r3),
                        t3 = vtrn2q_f32(r2, r3);
      // Query 4·half + i, keys 0..3: lo2(t0, t2), lo2(t1, t3), hi2(t0, t2), hi2(t1, t3).
      const bfloat16x8_t p01 = vcvtq_high_bf16_f32(vcvtq_low_bf16_f32(lo2(t0, t2)), lo2(t1, t3));
      const bfloat16x8_t p23 = vcvtq_high_bf16_f32(vcvtq_low_bf16_f32(hi2(t0, t2)), hi2(t1, t3));
      uint16_t* dst = pt + (kq * 4 + half * 2) * 8;
      vst1q_u16(dst, vreinterpretq_u16_bf16(p01));
      vst1q_u16(dst + 8, vreinterpretq_u16_bf16(p23));
    }
}

// o[r][c0 .. c0 + 8) = alpha[r]·o[r][..] + Σ_k P[r][k]·V[k][..] for the group's 8 rows (o row stride D).
template <int D>
void pv_tile_mmla(const uint16_t* pt, int nquads, const uint16_t* vt, int c0, const float* alpha, float* o) {
  float32x4_t acc[4][4];
#pragma GCC unroll 4
  for (int j = 0; j < 4; ++j)
#pragma GCC unroll 2
    for (int h = 0; h < 2; ++h) {
      const float32x4_t a = vmulq_n_f32(vld1q_f32(o + 2 * j * D + c0 + 4 * h), alpha[2 * j]);
      const float32x4_t b = vmulq_n_f32(vld1q_f32(o + (2 * j + 1) * D + c0 + 4 * h), alpha[2 * j + 1]);
      acc[j][2 * h] = lo2(a, b);
      acc[j][2 * h + 1] = hi2(a, b);
    }
  for (int kq = 0; kq < nquads; ++kq) {
    bfloat16x8_t p[4];
#pragma GCC unroll 4
    for (int j = 0; j < 4; ++j) p[j] = load_bf16x8(pt + (kq * 4 + j) * 8);
#pragma GCC unroll 4
    for (int d = 0; d < 4; ++d) {
      const bfloat16x8_t v = load_bf16x8(vt + kq * 4 * D + (c0 / 2 + d) * 8);
#pragma GCC unroll 4
      for (int j = 0; j < 4; ++j) acc[j][d] = vbfmmlaq_f32(acc[j][d], p[j], v);
    }
  }
#pragma GCC unroll 4
  for (int j = 0; j < 4; ++j)
#pragma GCC unroll 2
    for (int h = 0; h < 2; ++h) {
      vst1q_f32(o + 2 * j * D + c0 + 4 * h, lo2(acc[j][2 * h], acc[j][2 * h + 1]));
      vst1q_f32(o + (2 * j + 1) * D + c0 + 4 * h, hi2(acc[j][2 * h], acc[j][2 * h + 1]));
    }
}

// Keys [j0, j0 + nb) of head h into the K and V layouts; keys nb .. npad (a multiple of 4) are zero.
template <int D>
void gather_kv_mmla(const AttentionArgs& a, const int64_t* key_start, int h, int64_t j0, int nb, int npad,
                    uint16_t* kp, uint16_t* vt) {
  std::memset(kp + (nb & ~1) * D, 0, sizeof(uint16_t) * D * (npad - (nb & ~1)));
  std::memset(vt + (nb & ~3) * D, 0, sizeof(uint16_t) * D * (npad - (nb & ~3)));
  int s = 0;
  for (int i = 0; i < nb; ++i) {
    const int64_t j = j0 + i;
    int64_t row;
    const KvSegment& seg = kv_segment(a, key_start, j, s, &row);
    const int64_t off = row + static_cast<int64_t>(h) * D;
    const uint16_t* k16 = static_cast<const uint16_t*>(seg.k) + off;
    const uint16_t* v16 = static_cast<const uint16_t*>(seg.v) + off;
    uint16_t* kd = kp + (i / 2) * 2 * D + (i % 2) * 4;
    for (int c = 0; c < D / 4; ++c) vst1_u16(kd + c * 8, vld1_u16(k16 + 4 * c));
    uint16_t* vd = vt + (i / 4) * 4 * D + i % 4;
    for (int d = 0; d < D; ++d) vd[(d / 2) * 8 + (d % 2) * 4] = v16[d];
  }
}

template <int D>
struct FlashShapeMmla : vmath::FlashShape<F32x4, D> {
  using B = vmath::FlashShape<F32x4, D>;
  static_assert(B::G == 8 && B::NK == 12 && D % 8 == 0, "the tiles above: 8 queries, 12 keys, 8 dims");
  static constexpr bool kPairDot = true;
  // Query r's pair p in the Q layout above (chunk (p/2, r/2), query r%2's half, pair p%2 of it).
  static int q16_index(int p, int r) { return ((p / 2) * 4 + r / 2) * 4 + (r % 2) * 2 + p % 2; }
  static void pack_q_row(const float* qrow, int r, uint32_t* group) {
    vmath::pack_q_row_bf16<D, q16_index>(qrow, r, group);
  }
  static void gather(const AttentionArgs& a, const int64_t* key_start, int h, int64_t j0, int nb, int npad,
                     float* kb, float* vb) {
    gather_kv_mmla<D>(a, key_start, h, j0, nb, npad, reinterpret_cast<uint16_t*>(kb),
                      reinterpret_cast<uint16_t*>(vb));
  }
  static void qk(const uint32_t* qt16, const float* kb, int npad, float* st, float qscale) {
    const uint16_t* q = reinterpret_cast<const uint16_t*>(qt16);
    const uint16_t* kp = reinterpret_cast<const uint16_t*>(kb);
    for (int j = 0; j < npad; j += 12) qk_tile_mmla<D>(q, kp + j * D, st + j * 8, qscale);
  }
  static void pv(const float* st, int npad, const float* vb, const float* alpha, float* og, uint32_t* pp) {
    uint16_t* pt = reinterpret_cast<uint16_t*>(pp);
    pack_probs_mmla(st, npad / 4, pt);
    const uint16_t* vt = reinterpret_cast<const uint16_t*>(vb);
    for (int c0 = 0; c0 < D; c0 += 8) pv_tile_mmla<D>(pt, npad / 4, vt, c0, alpha, og);
  }
};

}  // namespace

void attention_task__neonbf16(const AttentionArgs& a, const int64_t* key_start, int head, int64_t q0,
                              int64_t q1) {
  if (a.head_dim == 64)
    vmath::flash_task<F32x4, 64, FlashShapeMmla<64>>(a, key_start, head, q0, q1);
  else
    vmath::flash_task<F32x4, 128, FlashShapeMmla<128>>(a, key_start, head, q0, q1);
}

}  // namespace sure::kernels::detail
