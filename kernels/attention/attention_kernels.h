// The attention variant table and the helpers the variants share. attention.cpp splits the work into tasks
// of (head, up to kMaxQueriesPerTask queries) and runs each with the selected variant (kernels/registry.h).
#pragma once

#include <cstdint>
#include <cstring>
#include <span>

#include "kernels/attention/attention.h"
#include "kernels/gemm/gemm.h"  // f32_to_bf16, bf16_to_f32
#include "kernels/registry.h"

namespace sure::kernels::detail {

// Few, long query ranges: a task reads all of its head's keys and values once (from DRAM when the cache is
// large), so one task per head and frame reads them once instead of once per 256 queries.
inline constexpr int kMaxQueriesPerTask = 1024;

// One task: queries [q0, q1) of head `head`. key_start[s] = first concatenated key index of segment s
// (key_start[nseg] = total keys).
using AttentionTaskFn = void (*)(const AttentionArgs& a, const int64_t* key_start, int head, int64_t q0,
                                 int64_t q1);

void attention_task__avx2(const AttentionArgs& a, const int64_t* key_start, int head, int64_t q0, int64_t q1);
// q8 K/V at a fast head_dim on AVX2: QKᵀ and PV on int16 (vpmaddwd; attention_i16dot_avx2.cpp).
void attention_task__avx2i16(const AttentionArgs& a, const int64_t* key_start, int head, int64_t q0,
                             int64_t q1);
// The same numerics on AVX512-VNNI (vpdpwssd; attention_i16dot_avx512vnni.cpp).
void attention_task__avx512vnni(const AttentionArgs& a, const int64_t* key_start, int head, int64_t q0,
                                int64_t q1);
// q8 K/V at a fast head_dim on AVX512-VNNI: QKᵀ and PV on int8 (vpdpbusd; attention_i8dot_avx512vnni.cpp).
void attention_task__avx512vnni_i8(const AttentionArgs& a, const int64_t* key_start, int head, int64_t q0,
                                   int64_t q1);
// The same on AVX-VNNI (VEX vpdpbusd; attention_i8dot_avx2vnni.cpp).
void attention_task__avx2vnni_i8(const AttentionArgs& a, const int64_t* key_start, int head, int64_t q0,
                                 int64_t q1);
void attention_task__avx512(const AttentionArgs& a, const int64_t* key_start, int head, int64_t q0,
                            int64_t q1);
void attention_task__neon(const AttentionArgs& a, const int64_t* key_start, int head, int64_t q0, int64_t q1);
// bf16 K/V with AttentionArgs::bf16_dot, head_dim 64 / 128, on AVX512-BF16 CPUs.
void attention_task__avx512bf16(const AttentionArgs& a, const int64_t* key_start, int head, int64_t q0,
                                int64_t q1);
// The same calls on FEAT_BF16 CPUs (BFMMLA).
void attention_task__neonbf16(const AttentionArgs& a, const int64_t* key_start, int head, int64_t q0,
                              int64_t q1);
// q8 K/V at a fast head_dim on FEAT_DotProd CPUs: QKᵀ and PV on int8 (SDOT; attention_i8dot_neondot.cpp).
void attention_task__neondot(const AttentionArgs& a, const int64_t* key_start, int head, int64_t q0,
                             int64_t q1);

// head_dim values with AVX2 / AVX-512 / NEON fast paths; others run attention_reference.
inline bool attention_fast_head_dim(int d) {
  return d == 32 || d == 64 || d == 96 || d == 128 || d == 256;
}

}  // namespace sure::kernels::detail

namespace sure::kernels {

// The numerics of a variant's QKᵀ and PV products.
enum class AttnDot : uint8_t {
  f32,   // fp32 (K/V widened or dequantised to fp32)
  bf16,  // bf16 Q, K, probabilities and V (the AttentionArgs::bf16_dot trade)
  i16,   // q8 K/V: int16 Q and probabilities, exact int32 sums
  i8,    // q8 K/V: int8 Q and probabilities, exact int32 sums
};

struct AttentionVariant {
  VariantInfo info;
  detail::AttentionTaskFn task;  // null: attention_reference runs the whole call
  bool (*accepts)(const AttentionArgs&);
  AttnDot dot;
};

// Every attention variant, best first, the reference last (it accepts every call).
std::span<const AttentionVariant> attention_variants();

}  // namespace sure::kernels

namespace sure::kernels::detail {

// Keys [0, key_limit(q)) may be visible to query q under the block-causal part of the mask (all keys without
// it).
inline int64_t key_limit(const AttentionMask* m, int64_t q, int64_t nk) {
  if (!m || m->q_block <= 0 || m->k_block <= 0) return nk;
  const int64_t blk = q / m->q_block + m->q_block_offset + 1;
  const int64_t lim = blk * m->k_block;
  return lim < 0 ? 0 : (lim > nk ? nk : lim);
}

inline bool key_visible(const AttentionMask* m, int64_t q, int64_t j, int64_t nk) {
  if (!m) return true;
  if (m->dense && !m->dense[q * m->ld + j]) return false;
  return j < key_limit(m, q, nk);
}

}  // namespace sure::kernels::detail
