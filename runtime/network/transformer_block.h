// The pre-norm transformer block shared by DINO, the aggregator's frame and global blocks and the camera head
// (layers/block.py):  x += ls1 ⊙ proj(attn(norm1(x)));  x += ls2 ⊙ fc2(gelu(fc1(norm2(x)))).
//
// The attention in the middle differs per user (own frame, KV cache, camera cache, RoPE kind), so a block
// runs as two calls around it: block_qkv() (norm1, qkv, per-head qk-norm) and block_finish() (proj +
// residual, MLP).
#pragma once

#include <cstdint>
#include <vector>

#include "kernels/attention/attention.h"
#include "kernels/gemm/gemm.h"

namespace sure {

struct LayerNormW {
  std::vector<float> w, b;  // [dim] affine; both empty for a non-affine norm
  float eps = 1e-5f;
  bool empty() const { return w.empty(); }
};

struct LinearW {
  kernels::PackedMatrix w;  // [out, in] (PyTorch layout), packed once at load
  std::vector<float> b;     // [out] or empty
  int in = 0, out = 0;
};

struct BlockW {
  int dim = 0, heads = 0, head_dim = 0, hidden = 0;
  LayerNormW norm1, norm2;      // [dim]
  LinearW qkv;                  // [3*dim, dim]; output rows (q | k | v) × (head, head_dim)
  LayerNormW q_norm, k_norm;    // [head_dim]; empty when the block has no qk-norm (DINO, camera head)
  LinearW proj;                 // [dim, dim]
  std::vector<float> ls1, ls2;  // [dim] LayerScale gammas
  LinearW fc1;                  // [hidden, dim]
  LinearW fc2;                  // [dim, hidden]
};

// Activation buffers of one block call, sized once for the largest token count.
struct BlockScratch {
  std::vector<float> xn;      // [T, dim]      normed input
  std::vector<float> qkv;     // [T, 3*dim]    q | k | v per token
  std::vector<float> attn;    // [T, dim]      attention output (heads concatenated)
  std::vector<float> hidden;  // [chunk, hidden] MLP hidden, processed in token chunks
  std::vector<uint8_t> kv8;   // [2, frame tokens, q8 row] one frame's K and V in q8 (self_attention)
  int64_t tokens = 0;
  void reserve(int64_t tokens, int dim, int hidden);
  void reserve_kv8(int64_t frame_tokens, int dim, int heads);  // for self_attention with q8 K/V
  int64_t bytes() const;
};

inline constexpr int64_t kMlpChunk = 2048;  // tokens per MLP chunk (bounds the hidden buffer)

// y[r] = LN(x[r]) for rows r < rows (y may equal x).
void layer_norm(const LayerNormW& n, int64_t rows, int dim, const float* x, int64_t ldx, float* y,
                int64_t ldy, int threads);

// y = act(x·Wᵀ + b)·gamma + residual.
void linear(const LinearW& l, int64_t rows, const float* x, int64_t ldx, float* y, int64_t ldy, int threads,
            kernels::Act act = kernels::Act::none, const float* gamma = nullptr,
            const float* residual = nullptr, int64_t ldr = 0);

// s.xn = norm1(x); s.qkv = qkv(s.xn); per-head q_norm / k_norm in place when present.
void block_qkv(const BlockW& b, int64_t tokens, const float* x, BlockScratch& s, int threads);

// out = attention of the nq queries of qkv (rows q | k | v of 3·dim, b's heads) over the keys and values of
// `segs` in `kv`, at b's head_dim scale (bf16_dot: AttentionArgs::bf16_dot). Every block's attention call.
void block_attention(const BlockW& b, int64_t nq, const float* qkv, const kernels::KvSegment* segs, int nseg,
                     kernels::KvType kv, bool bf16_dot, float* out, int threads);

// out = attention of the `tokens` queries of qkv (rows q | k | v, b's heads) over the same tokens' keys and
// values: DINO's blocks and the aggregator's frame blocks. kv = f32 reads K and V as they are; kv = q8 (the
// q8 mode) first rounds them per token and head as the q8 KV cache does (into s.kv8, reserve_kv8), so that
// every attention of that mode runs on int8 K/V.
void self_attention(const BlockW& b, int64_t tokens, const float* qkv, kernels::KvType kv, float* out,
                    BlockScratch& s, int threads);

// x += ls1 ⊙ proj(s.attn); x += ls2 ⊙ fc2(gelu(fc1(norm2(x)))).
void block_finish(const BlockW& b, int64_t tokens, float* x, BlockScratch& s, int threads);

}  // namespace sure
