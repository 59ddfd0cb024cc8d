#include "runtime/network/transformer_block.h"

#include <algorithm>

#include "kernels/norm/norm.h"
#include "kernels/parallel.h"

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

int64_t BlockScratch::bytes() const {
  return static_cast<int64_t>(xn.size() + qkv.size() + attn.size() + hidden.size()) * 4;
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
