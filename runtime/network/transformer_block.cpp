#include "runtime/network/transformer_block.h"

#include <algorithm>
#include <cmath>

#include "kernels/check.h"
#include "kernels/norm/norm.h"
#include "kernels/parallel.h"
#include "runtime/network/kv_cache.h"

namespace sure {

void BlockScratch::reserve(int64_t t, int dim, int hid) {
  tokens = std::max(tokens, t);
  auto grow = [](std::vector<float>& v, int64_t n) {
    if (static_cast<int64_t>(v.size()) < n) v.resize(n);
  };
  grow(xn, t * dim);
  grow(qkv, t * 3 * dim);
  grow(attn, t * dim);
  grow(hidden, std::min<int64_t>(t, kMlpChunk) * hid);
}

void BlockScratch::reserve_kv8(int64_t frame_tokens, int dim, int heads) {
  const int64_t n = 2 * frame_tokens * kernels::kv_row_bytes(kernels::KvType::q8, heads, dim / heads);
  if (static_cast<int64_t>(kv8.size()) < n) kv8.resize(n);
}

int64_t BlockScratch::bytes() const {
  return static_cast<int64_t>(xn.size() + qkv.size() + attn.size() + hidden.size()) * 4 +
         static_cast<int64_t>(kv8.size());
}

void layer_norm(const LayerNormW& n, int64_t rows, int dim, const float* x, int64_t ldx, float* y,
                int64_t ldy, int threads) {
  kernels::layernorm(rows, dim, x, ldx, n.w.empty() ? nullptr : n.w.data(),
                     n.b.empty() ? nullptr : n.b.data(), n.eps, y, ldy, threads);
}

void linear(const LinearW& l, int64_t rows, const float* x, int64_t ldx, float* y, int64_t ldy, int threads,
            kernels::Act act, const float* gamma, const float* residual, int64_t ldr) {
  kernels::Epilogue ep;
  ep.bias = l.b.empty() ? nullptr : l.b.data();
  ep.act = act;
  ep.gamma = gamma;
  ep.residual = residual;
  ep.ldr = ldr;
  kernels::gemm(static_cast<int>(rows), x, ldx, l.w, y, ldy, ep, threads);
}

void block_qkv(const BlockW& b, int64_t tokens, const float* x, BlockScratch& s, int threads) {
  const int c = b.dim;
  layer_norm(b.norm1, tokens, c, x, c, s.xn.data(), c, threads);
  linear(b.qkv, tokens, s.xn.data(), c, s.qkv.data(), 3 * c, threads);
  if (b.q_norm.empty()) return;
  // Per token, the heads of q (and of k) are contiguous rows of head_dim: one norm call per token and tensor.
  constexpr int64_t kChunk = 64;
  const int64_t chunks = (tokens + kChunk - 1) / kChunk;
  float* qkv = s.qkv.data();
  kernels::parallel_for(chunks, threads, [&](int64_t ch) {
    const int64_t t1 = std::min(tokens, (ch + 1) * kChunk);
    for (int64_t t = ch * kChunk; t < t1; ++t) {
      float* q = qkv + t * 3 * c;
      layer_norm(b.q_norm, b.heads, b.head_dim, q, b.head_dim, q, b.head_dim, 1);
      layer_norm(b.k_norm, b.heads, b.head_dim, q + c, b.head_dim, q + c, b.head_dim, 1);
    }
  });
}

void block_attention(const BlockW& b, int64_t nq, const float* qkv, const kernels::KvSegment* segs, int nseg,
                     kernels::KvType kv, bool bf16_dot, float* out, int threads) {
  kernels::AttentionArgs a{};
  a.q = qkv;
  a.q_ld = 3 * b.dim;
  a.nq = nq;
  a.heads = b.heads;
  a.head_dim = b.head_dim;
  a.segments = segs;
  a.nseg = nseg;
  a.kv_type = kv;
  a.bf16_dot = bf16_dot;
  a.scale = 1.0f / std::sqrt(static_cast<float>(b.head_dim));
  a.out = out;
  a.out_ld = b.dim;
  kernels::attention(a, threads);
}

void self_attention(const BlockW& b, int64_t tokens, const float* qkv, kernels::KvType kv, float* out,
                    BlockScratch& s, int threads) {
  const int C = b.dim;
  kernels::KvSegment seg{qkv + C, qkv + 2 * C, tokens, 3 * C};
  if (kv == kernels::KvType::q8) {
    const int64_t row = kernels::kv_row_bytes(kv, b.heads, b.head_dim);
    if (static_cast<int64_t>(s.kv8.size()) < 2 * tokens * row)
      kernels::precondition_failed("self_attention", "q8 K/V scratch not reserved for this many tokens");
    uint8_t* k8 = s.kv8.data();
    uint8_t* v8 = k8 + tokens * row;
    constexpr int64_t kRows = 64;  // rows per task (each row is quantised on its own: any split is exact)
    kernels::parallel_for((tokens + kRows - 1) / kRows, threads, [&](int64_t t) {
      const int64_t r0 = t * kRows, n = std::min(kRows, tokens - r0);
      const float* x = qkv + r0 * 3 * C;
      put_kv_rows(x + C, 3 * C, static_cast<int>(n), C, b.heads, kv, k8 + r0 * row);
      put_kv_rows(x + 2 * C, 3 * C, static_cast<int>(n), C, b.heads, kv, v8 + r0 * row);
    });
    seg = {k8, v8, tokens, row};
  }
  block_attention(b, tokens, qkv, &seg, 1, kv, false, out, threads);
}

void block_finish(const BlockW& b, int64_t tokens, float* x, BlockScratch& s, int threads) {
  const int c = b.dim;
  linear(b.proj, tokens, s.attn.data(), c, x, c, threads, kernels::Act::none, b.ls1.data(), x, c);
  for (int64_t t0 = 0; t0 < tokens; t0 += kMlpChunk) {
    const int64_t m = std::min(kMlpChunk, tokens - t0);
    float* xc = x + t0 * c;
    layer_norm(b.norm2, m, c, xc, c, s.xn.data(), c, threads);
    linear(b.fc1, m, s.xn.data(), c, s.hidden.data(), b.hidden, threads, kernels::Act::gelu);
    linear(b.fc2, m, s.hidden.data(), b.hidden, xc, c, threads, kernels::Act::none, b.ls2.data(), xc, c);
  }
}

}  // namespace sure
