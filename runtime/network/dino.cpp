#include "runtime/network/dino.h"

#include <algorithm>
#include <cmath>
#include <cstring>

#include "kernels/resample/resample.h"

namespace sure {

Dino::Dino(const Model& model, int height, int width, BlockScratch* scratch, kernels::KvType self_kv)
    : m_(model), h_(height), w_(width), s_(scratch), self_kv_(self_kv) {
  const Arch& c = m_.arch();
  ph_ = h_ / c.patch_size;
  pw_ = w_ / c.patch_size;
  const int np = ph_ * pw_, C = c.dino.embed_dim, g = c.pos_grid();
  tokens_ = 1 + c.dino.num_registers + np;
  pos_.resize(static_cast<size_t>(1 + np) * C);
  const std::vector<float>& src = m_.dino().pos_embed;
  std::copy(src.begin(), src.begin() + C, pos_.begin());
  if (ph_ == g && pw_ == g)
    std::copy(src.begin() + C, src.end(), pos_.begin() + C);
  else
    kernels::resize_bicubic_aa(src.data() + C, g, g, C, pos_.data() + C, ph_, pw_);
  patches_.resize(static_cast<size_t>(np) * 3 * c.patch_size * c.patch_size);
  x_.resize(static_cast<size_t>(tokens_) * C);
  reserve_scratch();
}

void Dino::reserve_scratch() const {
  const auto& d = m_.arch().dino;
  s_->reserve(tokens_, d.embed_dim, d.mlp_hidden);
  if (self_kv_ == kernels::KvType::q8) s_->reserve_kv8(tokens_, d.embed_dim, d.num_heads);
}

int64_t Dino::bytes() const {
  return static_cast<int64_t>(pos_.size() + patches_.size() + x_.size()) * 4;
}

void Dino::forward(const float* chw, float* patch_tokens, int64_t ld, float* descriptor, int threads) {
  const Arch& c = m_.arch();
  const DinoW& w = m_.dino();
  const int p = c.patch_size, C = c.dino.embed_dim, R = c.dino.num_registers, np = ph_ * pw_, k = 3 * p * p;

  // Gather the 14×14 patches (the conv's im2col, OIHW order c, ky, kx).
  for (int r = 0; r < ph_; ++r)
    for (int q = 0; q < pw_; ++q) {
      float* row = patches_.data() + static_cast<int64_t>(r * pw_ + q) * k;
      for (int ch = 0; ch < 3; ++ch)
        for (int ky = 0; ky < p; ++ky)
          for (int kx = 0; kx < p; ++kx) {
            row[(ch * p + ky) * p + kx] = chw[(static_cast<int64_t>(ch) * h_ + r * p + ky) * w_ + q * p + kx];
          }
    }

  // Tokens: [cls + pos0, registers, patches + pos].
  float* x = x_.data();
  for (int i = 0; i < C; ++i) x[i] = w.cls[i] + pos_[i];
  std::memcpy(x + C, w.registers.data(), sizeof(float) * R * C);
  float* xp = x + static_cast<int64_t>(1 + R) * C;
  linear(w.patch_embed, np, patches_.data(), k, xp, C, threads, kernels::Act::none, nullptr, pos_.data() + C,
         C);

  BlockScratch& s = *s_;
  for (int b = 0; b < c.dino.depth; ++b) {
    const BlockW& blk = w.blocks[b];
    block_qkv(blk, tokens_, x, s, threads);
    self_attention(blk, tokens_, s.qkv.data(), self_kv_, s.attn.data(), s, threads);
    block_finish(blk, tokens_, x, s, threads);

    if (descriptor && b == c.descriptor_block()) {
      std::vector<double> acc(C, 0.0);
      for (int t = 0; t < np; ++t)
        for (int i = 0; i < C; ++i) acc[i] += xp[static_cast<int64_t>(t) * C + i];
      double n2 = 0;
      for (int i = 0; i < C; ++i) n2 += acc[i] * acc[i];
      const double inv = n2 > 0 ? 1.0 / std::sqrt(n2) : 0.0;
      for (int i = 0; i < C; ++i) descriptor[i] = static_cast<float>(acc[i] * inv);
    }
  }
  layer_norm(w.norm, np, C, xp, C, patch_tokens, ld, threads);
}

}  // namespace sure
