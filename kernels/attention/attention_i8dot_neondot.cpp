// FEAT_DotProd flash attention on q8 K/V (the variant of every q8 call at a fast head_dim on aarch64 CPUs
// with asimddp; without it q8 runs the fp32 tiles of attention_flash__neon): the NEON counterpart of
// attention_i16dot_avx2.cpp, on int8 products. The shared flash_task (attention_impl.h) runs the blocks, the
// masking and the fp32 online softmax; this file gives it its layouts and products (the kPairDot hooks), both
// on
//
//   SDOT acc.4s, a.16b, b.4b[l]:  acc.i32[i] += Σ_{k<4} a.i8[4i+k]·b.i8[4l+k]   (exact)
//
// QKᵀ: each query row is rounded to int8 once per task with the KV cache's quantiser (kernels::quantize_q8:
//      q8 = round(q / sq), sq = max|q| / 127); the block's int8 key rows are used as stored:
//        St[j][i] = float(Σ_d q8[i][d]·k8[j][d]) · (sq_i·scale·log2e) · sk_j
//      (exact int32: 256·127·127 < 2^31). a = 4 queries × 4 dims, b = 4 keys × 4 dims (K transposed at
//      gather time). Tile 12 keys × 8 queries = 24 accumulators; per 4 dims: 2 Q loads, 3 K loads, 24 SDOT.
// PV:  the value scale goes into the probabilities, p'[j][r] = p[j][r]·sv_j (p <= 1), rounded per query row
//      and block to the 256 steps of a byte, u8 = round(p' / sp_r) with sp_r = max_j p'[j][r] / 255, stored
//      as s8 = u8 − 128 (SDOT is signed); the 128 comes back as 128·Σ_j v8[j][:], the block's column sums
//      taken at gather time, which start the accumulators:
//        O[r][:] = alpha_r·O[r][:] + float(128·Σ_j v8[j][:] + Σ_j s8[j][r]·v8[j][:]) · sp_r
//      (exact int32: 2·96·128·127 < 2^31). a = 4 dims × 4 keys (V transposed at gather time), b = 4 rows ×
//      4 keys. Tile 8 rows (the group) × 8 dims = 16 accumulators; per 4 keys: 2 P loads, 2 V loads, 16 SDOT.
// Error against fp32 products on the same q8 K/V: each q moves by at most max|q|/254, so a score moves by at
// most δ = scale·max|q|·max_j Σ_d |k_jd| / 254 and an output by at most (e^{2δ} − 1)·max|V|; each p' moves by
// at most half its row's step, sp_r/2, and |v8| <= 127 with sv_j·127 <= max|V|, so a block of n keys moves
// an output by at most n·max_j p_j·max|V| / (510·l) (l the softmax sum). int8 is coarser than AVX2's int16:
// a probability below 1/510 of its block's largest rounds to 0 (tests/kernels/test_attention.cpp holds the
// variant to these bounds). Q's rounding dominates the model-level error, so P stays one byte rather than
// two (a second SDOT per PV product); the measured figures and that comparison: docs/precision.md.
//
// Layouts (the flash_task buffers, read as bytes; BK keys per block):
//   Q (per group)  int8 at (c·8 + i)·4 + b: q8[i][4c + b]; then sq_i (fp32) at word 2D + i
//   K (per block)  int8 at (c·BK + j)·4 + b: k8[j][4c + b]; sk_j (fp32) at float offset BK·D/4
//   V (per block)  int8 at (q·D + d)·4 + k: v8[4q + k][d]; sv_j (fp32) at float offset BK·D/4, then the
//                  column sums Σ_j v8[j][d] (int32, D of them)
//   P (per group)  int8 at (q·8 + r)·4 + k: s8[4q + k][r]; sp_r on the stack
#include <arm_neon.h>

#include "kernels/attention/attention_impl.h"

namespace sure::kernels::detail {
namespace {

using vmath::F32x4;
using vmath::kv_q8_row;
using vmath::KvQ8Row;

constexpr int kG = 8, kNK = 12;  // the NEON query group and QK tile (FlashShape<F32x4, D>)

// st[k·8 + i] = float(Σ_c dot4(q[(c·8 + i)·4 ..], kt[(c·BK + k)·4 ..])) · sq[i]·sk[k] for the 12 keys at kt.
template <int D, int BK>
void qk_tile_i8(const int8_t* q, const int8_t* kt, const float* sk, const float32x4_t sq[2], float* st) {
  int32x4_t acc[kNK][2];
#pragma GCC unroll 12
  for (int k = 0; k < kNK; ++k) acc[k][0] = acc[k][1] = vdupq_n_s32(0);
#pragma GCC unroll 2
  for (int c = 0; c < D / 4; ++c) {
    const int8x16_t q0 = vld1q_s8(q + c * 32), q1 = vld1q_s8(q + c * 32 + 16);
#pragma GCC unroll 3
    for (int kr = 0; kr < 3; ++kr) {
      const int8x16_t kv = vld1q_s8(kt + c * BK * 4 + kr * 16);
      acc[4 * kr][0] = vdotq_laneq_s32(acc[4 * kr][0], q0, kv, 0);
      acc[4 * kr][1] = vdotq_laneq_s32(acc[4 * kr][1], q1, kv, 0);
      acc[4 * kr + 1][0] = vdotq_laneq_s32(acc[4 * kr + 1][0], q0, kv, 1);
      acc[4 * kr + 1][1] = vdotq_laneq_s32(acc[4 * kr + 1][1], q1, kv, 1);
      acc[4 * kr + 2][0] = vdotq_laneq_s32(acc[4 * kr + 2][0], q0, kv, 2);
      acc[4 * kr + 2][1] = vdotq_laneq_s32(acc[4 * kr + 2][1], q1, kv, 2);
      acc[4 * kr + 3][0] = vdotq_laneq_s32(acc[4 * kr + 3][0], q0, kv, 3);
      acc[4 * kr + 3][1] = vdotq_laneq_s32(acc[4 * kr + 3][1], q1, kv, 3);
    }
  }
#pragma GCC unroll 12
  for (int k = 0; k < kNK; ++k)
#pragma GCC unroll 2
    for (int v = 0; v < 2; ++v)
      vst1q_f32(st + k * kG + v * 4, vmulq_f32(vcvtq_f32_s32(acc[k][v]), vmulq_n_f32(sq[v], sk[k])));
}

// p'[j][r] = st[j·8 + r]·sv[j] rounded per row r to u8 = round(p' / sp[r]), sp[r] = max_j p'[j][r] / 255
// (0 for a row that sees no key of the block), stored as u8 − 128 in the P layout.
void pack_probs_i8(const float* st, int npad, const float* sv, uint8_t* pp, float* sp) {
  for (int v = 0; v < 2; ++v) {
    const float* s = st + v * 4;
    float32x4_t mx = vdupq_n_f32(0.f);
    for (int j = 0; j < npad; ++j) mx = vmaxq_f32(mx, vmulq_n_f32(vld1q_f32(s + j * kG), sv[j]));
    vst1q_f32(sp + v * 4, vdivq_f32(mx, vdupq_n_f32(255.f)));
    const float32x4_t inv = vreinterpretq_f32_u32(
        vandq_u32(vreinterpretq_u32_f32(vdivq_f32(vdupq_n_f32(255.f), mx)), vcgtq_f32(mx, vdupq_n_f32(0.f))));
    for (int q = 0; q < npad / 4; ++q) {
      uint32x4_t w = vdupq_n_u32(0);
#pragma GCC unroll 4
      for (int k = 0; k < 4; ++k) {  // round to nearest even, in [0, 255]; key k goes in byte k of a row
        const int j = 4 * q + k;
        const uint32x4_t u = vcvtnq_u32_f32(vmulq_f32(vmulq_n_f32(vld1q_f32(s + j * kG), sv[j]), inv));
        w = vorrq_u32(w, vshlq_u32(u, vdupq_n_s32(8 * k)));
      }
      vst1q_u8(pp + (q * kG + v * 4) * 4, veorq_u8(vreinterpretq_u8_u32(w), vdupq_n_u8(0x80)));
    }
  }
}

// o[r][c0 .. c0 + 8) = alpha[r]·o[r][..] + float(128·cs[c0 ..] + Σ_q dot4(vt[(q·D + c0)·4 ..], pp[(q·8 +
// r)·4 ..]))·sp[r] for the group's 8 rows (o row stride D).
template <int D>
void pv_tile_i8(const int8_t* pp, int nquads, const int8_t* vt, const int32_t* cs, int c0, const float* alpha,
                const float* sp, float* o) {
  const int32x4_t base[2] = {vshlq_n_s32(vld1q_s32(cs + c0), 7), vshlq_n_s32(vld1q_s32(cs + c0 + 4), 7)};
  int32x4_t acc[kG][2];
#pragma GCC unroll 8
  for (int r = 0; r < kG; ++r) acc[r][0] = base[0], acc[r][1] = base[1];
  for (int q = 0; q < nquads; ++q) {
    const int8x16_t p0 = vld1q_s8(pp + q * 32), p1 = vld1q_s8(pp + q * 32 + 16);
#pragma GCC unroll 2
    for (int c = 0; c < 2; ++c) {
      const int8x16_t v = vld1q_s8(vt + (q * D + c0 + 4 * c) * 4);
      acc[0][c] = vdotq_laneq_s32(acc[0][c], v, p0, 0);
      acc[1][c] = vdotq_laneq_s32(acc[1][c], v, p0, 1);
      acc[2][c] = vdotq_laneq_s32(acc[2][c], v, p0, 2);
      acc[3][c] = vdotq_laneq_s32(acc[3][c], v, p0, 3);
      acc[4][c] = vdotq_laneq_s32(acc[4][c], v, p1, 0);
      acc[5][c] = vdotq_laneq_s32(acc[5][c], v, p1, 1);
      acc[6][c] = vdotq_laneq_s32(acc[6][c], v, p1, 2);
      acc[7][c] = vdotq_laneq_s32(acc[7][c], v, p1, 3);
    }
  }
#pragma GCC unroll 8
  for (int r = 0; r < kG; ++r)
#pragma GCC unroll 2
    for (int c = 0; c < 2; ++c) {
      float* dst = o + r * D + c0 + 4 * c;
      vst1q_f32(dst, vfmaq_n_f32(vmulq_n_f32(vld1q_f32(dst), alpha[r]), vcvtq_f32_s32(acc[r][c]), sp[r]));
    }
}

// Keys/values [j0, j0 + nb) of head h into the K and V layouts with their scales and V's column sums; keys
// nb .. npad (a multiple of 4) are zero with scale 0.
template <int D, int BK>
void gather_kv_i8(const AttentionArgs& a, const int64_t* key_start, int h, int64_t j0, int nb, int npad,
                  int8_t* kt, float* sk, int8_t* vt, float* sv, int32_t* cs) {
  std::memset(vt + (nb & ~3) * D, 0, D * (npad - (nb & ~3)));
  for (int c = 0; c < D / 4; ++c) std::memset(kt + (c * BK + nb) * 4, 0, 4 * (npad - nb));
  int32_t sum[D] = {};
  int s = 0;
  for (int i = 0; i < nb; ++i) {
    const KvQ8Row q = kv_q8_row(a, key_start, j0 + i, h, D, s);
    sk[i] = q.sk;
    sv[i] = q.sv;
    for (int c = 0; c < D / 4; ++c) std::memcpy(kt + (c * BK + i) * 4, q.k + 4 * c, 4);
    int8_t* vd = vt + (i / 4) * 4 * D + i % 4;
    for (int d = 0; d < D; ++d) {
      vd[4 * d] = q.v[d];
      sum[d] += q.v[d];
    }
  }
  for (int i = nb; i < npad; ++i) sk[i] = sv[i] = 0.f;
  std::memcpy(cs, sum, sizeof(sum));
}

template <class S, int D>
struct FlashShapeI8Dot : vmath::FlashShape<S, D> {
  using B = vmath::FlashShape<S, D>;
  static_assert(B::G == kG && B::NK == kNK && D % 8 == 0 && B::BK <= 96, "the tiles and bounds above");
  static constexpr bool kPairDot = true;
  static constexpr int kQWords = 2 * D + kG;     // the int8 values (D·8 bytes), then the query scales
  static constexpr int kScales = B::BK * D / 4;  // float offset of a block's scales in kb / vb

  static void pack_q_row(const float* qrow, int r, uint32_t* group) {
    int8_t q8[D] = {};
    const float sq = qrow ? quantize_q8(qrow, D, q8) : 0.f;
    uint8_t* bytes = reinterpret_cast<uint8_t*>(group);
    for (int c = 0; c < D / 4; ++c) std::memcpy(bytes + (c * kG + r) * 4, q8 + 4 * c, 4);
    std::memcpy(group + 2 * D + r, &sq, 4);  // no aliasing stores (the buffer is float)
  }
  static void gather(const AttentionArgs& a, const int64_t* key_start, int h, int64_t j0, int nb, int npad,
                     float* kb, float* vb) {
    gather_kv_i8<D, B::BK>(a, key_start, h, j0, nb, npad, reinterpret_cast<int8_t*>(kb), kb + kScales,
                           reinterpret_cast<int8_t*>(vb), vb + kScales,
                           reinterpret_cast<int32_t*>(vb + kScales + B::BK));
  }
  static void qk(const uint32_t* qt16, const float* kb, int npad, float* st, float qscale) {
    const float* sq = reinterpret_cast<const float*>(qt16 + 2 * D);
    const float32x4_t sqv[2] = {vmulq_n_f32(vld1q_f32(sq), qscale), vmulq_n_f32(vld1q_f32(sq + 4), qscale)};
    const int8_t* q = reinterpret_cast<const int8_t*>(qt16);
    const int8_t* kt = reinterpret_cast<const int8_t*>(kb);
    for (int j = 0; j < npad; j += kNK)
      qk_tile_i8<D, B::BK>(q, kt + j * 4, kb + kScales + j, sqv, st + j * kG);
  }
  static void pv(const float* st, int npad, const float* vb, const float* alpha, float* og, uint32_t* pp) {
    float sp[kG];
    uint8_t* p8 = reinterpret_cast<uint8_t*>(pp);
    pack_probs_i8(st, npad, vb + kScales, p8, sp);
    const int8_t* vt = reinterpret_cast<const int8_t*>(vb);
    const int32_t* cs = reinterpret_cast<const int32_t*>(vb + kScales + B::BK);
    for (int c0 = 0; c0 < D; c0 += 8)
      pv_tile_i8<D>(reinterpret_cast<const int8_t*>(p8), npad / 4, vt, cs, c0, alpha, sp, og);
  }
};

}  // namespace

void attention_task__neondot(const AttentionArgs& a, const int64_t* key_start, int head, int64_t q0,
                             int64_t q1) {
  vmath::flash_task_any_dim<F32x4, FlashShapeI8Dot>(a, key_start, head, q0, q1, "attention_task__neondot");
}

}  // namespace sure::kernels::detail
