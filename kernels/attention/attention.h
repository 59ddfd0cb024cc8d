// Fused multi-head attention (flash style): out = softmax(scale·Q·Kᵀ + mask)·V per head, with an online
// softmax in fp32, keys processed in blocks, so the nq × nk score matrix is never materialised.
//
// Layout: token-major, heads contiguous inside a token: element (token t, head h, dim d) of Q, K, V and out
// sits at base[t*ld + h*head_dim + d]. Keys/values are the concatenation, in order, of `nseg` segments (e.g.
// the frame's own tokens plus cached tokens), each with its own base pointers and token stride; K/V are fp32,
// bf16 (raw uint16 bit patterns) or q8, one type per call. Q and out are fp32; out must not overlap Q, K or
// V. q8 K/V: a token row holds the int8 values [heads·head_dim] (the head-major order above), then one fp32
// scale per head [heads] at byte heads·head_dim (value = q · scale, kernels::quantize_q8 per token and head);
// ld_token counts bytes, at least heads·(head_dim + 4). The cache stays 8-bit: the fp32 variants dequantise a
// block of keys into their fp32 key/value tile (registers and L1) as they read them; on AVX2 (without
// AVX-512) and on aarch64 CPUs with FEAT_DotProd, q8 calls at a fast head_dim run on integer dot products
// instead (see Numerics).
//
// Mask (optional, null = every query sees every key): a dense boolean matrix dense[q*ld + j] != 0 -> query q
// sees key j (j indexes the concatenated keys), and/or block-causal: q sees j iff j/k_block <= q/q_block +
// q_block_offset (enabled when q_block > 0 and k_block > 0). When both are given a key must pass both.
// A query that sees no key gets an output row of zeros.
//
// Numerics: scores, running max/sum and the output accumulator are fp32 at every level; the result does not
// depend on `threads` (work is split into fixed (head × 64-query) tasks, each computed in a fixed order).
// q8 K/V on AVX2 without AVX-VNNI: Q is rounded to int16 per query (max|q|/32767 steps) and the probabilities, times the value
// scales, to int16 per query and key block; QKᵀ and PV are exact int32 sums of int16 × int8 products
// (vpmaddwd), scaled to fp32 once per score and once per block and output (attention_i16dot_avx2.cpp
// derives the bound an output keeps from the fp32 products; measured errors: docs/precision.md).
// q8 K/V on FEAT_DotProd, AVX512-VNNI and AVX-VNNI: the same with int8 Q (max|q|/127 steps, the KV cache's
// quantiser) and the probabilities in 256 steps per query and key block (SDOT, vpdpbusd;
// attention_i8dot_neondot.cpp: coarser, see there and the measured figures in
// tests/kernels/test_attention.cpp).
// head_dim 32, 64, 96, 128 and 256 have AVX2 / AVX-512 fast paths (64 and 128 tuned); any other head_dim runs
// the scalar reference.
#pragma once

#include <cstdint>

namespace sure::kernels {

enum class KvType { f32, bf16, q8 };

// One token's K (or V) row of `heads` × head_dim values in `type`: bytes (q8: values and scales).
inline int64_t kv_row_bytes(KvType type, int heads, int head_dim) {
  const int64_t w = int64_t(heads) * head_dim;
  return type == KvType::f32 ? 4 * w : type == KvType::bf16 ? 2 * w : w + 4 * int64_t(heads);
}
// A KvSegment's ld_token for rows of that layout: elements (f32, bf16) or, for q8, bytes (values and scales).
inline int64_t kv_ld_token(KvType type, int heads, int head_dim) {
  return type == KvType::q8 ? kv_row_bytes(type, heads, head_dim) : int64_t(heads) * head_dim;
}
// The q8 row's scale of head h (unaligned allowed).
inline float kv_q8_scale(const void* row, int heads, int head_dim, int h) {
  float s;
  __builtin_memcpy(&s, static_cast<const unsigned char*>(row) + int64_t(heads) * head_dim + 4 * h, 4);
  return s;
}

struct KvSegment {
  const void* k =
      nullptr;  // float*, uint16_t* (bf16) or int8 rows with scales (q8), per AttentionArgs::kv_type
  const void* v = nullptr;
  int64_t tokens = 0;
  int64_t ld_token = 0;  // elements (q8: bytes) between consecutive tokens (same for k and v)
};

struct AttentionMask {
  const uint8_t* dense = nullptr;  // [nq, ld] or null
  int64_t ld = 0;
  int q_block = 0, k_block = 0;  // block-causal when both > 0
  int q_block_offset = 0;
};

struct AttentionArgs {
  const float* q = nullptr;
  int64_t q_ld = 0;
  int64_t nq = 0;
  int heads = 0;
  int head_dim = 0;  // any; 32/64/96/128/256 fast
  const KvSegment* segments = nullptr;
  int nseg = 0;
  KvType kv_type = KvType::f32;
  float scale = 1.0f;
  const AttentionMask* mask = nullptr;
  float* out = nullptr;
  int64_t out_ld = 0;
  // Opt-in speed/accuracy trade: with bf16 K/V, head_dim 64/128 and an AVX512-BF16 or FEAT_BF16 CPU
  // (bf16_native()), round Q and the softmax probabilities to bf16 and compute QKᵀ and PV with vdpbf16ps /
  // BFMMLA (scores carry Q's bf16 rounding and the weights of V their own; the softmax sums stay fp32; speed
  // and accuracy: docs/precision.md, docs/arm64.md). Ignored elsewhere, so results then depend on the CPU.
  bool bf16_dot = false;
};

void attention(const AttentionArgs& args, int threads = 1);  // dispatched on active_isa()
void attention_reference(const AttentionArgs& args);         // scalar, two-pass softmax, double accumulation

}  // namespace sure::kernels
