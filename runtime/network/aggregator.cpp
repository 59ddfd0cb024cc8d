#include "runtime/network/aggregator.h"

#include <cmath>
#include <cstring>

#include "kernels/rope/rope.h"
#include "runtime/network/rope_tables.h"

namespace sure {

void special_tokens(const Model& model, int g, int scale_frames, float* out) {
  const AggregatorW& w = model.aggregator();
  const int C = model.arch().embed_dim, R = model.arch().dino.num_registers;
  const int cam = g == 0 ? 0 : 1, scale = g < scale_frames ? 0 : 1;
  std::memcpy(out, w.camera_token.data() + cam * C, sizeof(float) * C);
  std::memcpy(out + C, w.register_token.data() + static_cast<int64_t>(cam) * R * C, sizeof(float) * R * C);
  std::memcpy(out + static_cast<int64_t>(1 + R) * C, w.scale_token.data() + scale * C, sizeof(float) * C);
}

Aggregator::Aggregator(const Model& model, int ph, int pw, int max_step_frames, BlockScratch* scratch,
                       kernels::KvType self_kv)
    : m_(model), ph_(ph), pw_(pw), s_(scratch), self_kv_(self_kv) {
  const Arch& c = m_.arch();
  P_ = c.special_tokens() + ph * pw;
  const int half = c.head_dim() / 2;
  cos2_.resize(static_cast<size_t>(P_) * half);
  sin2_.resize(cos2_.size());
  rope2d_table(ph, pw, c.special_tokens(), c.head_dim(), cos2_.data(), sin2_.data());
  set_max_step(max_step_frames);
}

void Aggregator::set_max_step(int max_step_frames) {
  const Arch& c = m_.arch();
  max_frames_ = max_step_frames;
  const size_t rope = static_cast<size_t>(max_frames_) * P_ * (c.head_dim() / 2);
  cos3_ = std::vector<float>(rope);  // fresh vectors: the old buffers are freed, not kept as capacity
  sin3_ = std::vector<float>(rope);
  s_->reserve(static_cast<int64_t>(max_frames_) * P_, c.embed_dim, c.mlp_hidden);
  if (self_kv_ == kernels::KvType::q8) s_->reserve_kv8(P_, c.embed_dim, c.num_heads);
}

int64_t Aggregator::bytes() const {
  return static_cast<int64_t>(cos2_.size() * 2 + cos3_.size() * 2) * 4;
}

void Aggregator::frame_block(const BlockW& b, int frames, float* x, int threads) {
  const int C = b.dim;
  const int64_t T = static_cast<int64_t>(frames) * P_;
  block_qkv(b, T, x, *s_, threads);
  for (int i = 0; i < frames; ++i) {
    float* q = s_->qkv.data() + static_cast<int64_t>(i) * P_ * 3 * C;
    kernels::rope_rotate_half_2d(q, P_, b.heads, b.head_dim, 3 * C, cos2_.data(), sin2_.data());
    kernels::rope_rotate_half_2d(q + C, P_, b.heads, b.head_dim, 3 * C, cos2_.data(), sin2_.data());
    self_attention(b, P_, q, self_kv_, s_->attn.data() + static_cast<int64_t>(i) * P_ * C, *s_, threads);
  }
  block_finish(b, T, x, *s_, threads);
}

void Aggregator::global_block(int layer, const BlockW& b, int frames, float* x, KvCache& cache,
                              const KvCache::Step& st, int threads) {
  const int C = b.dim;
  const int64_t T = static_cast<int64_t>(frames) * P_;
  block_qkv(b, T, x, *s_, threads);
  float* qkv = s_->qkv.data();
  kernels::rope_interleaved(qkv, T, b.heads, b.head_dim, 3 * C, cos3_.data(), sin3_.data());
  kernels::rope_interleaved(qkv + C, T, b.heads, b.head_dim, 3 * C, cos3_.data(), sin3_.data());
  cache.evict(layer, st);  // first: the step's frame may take the evicted frame's slot
  for (int i = 0; i < frames; ++i) {
    const float* f = qkv + static_cast<int64_t>(i) * P_ * 3 * C;
    cache.store(layer, st, i, f + C, f + 2 * C, 3 * C);
  }
  const int nseg = cache.segments(layer, st, segs_.data());
  // bf16 mode: QKᵀ with vdpbf16ps on bf16-rounded Q where the CPU has AVX512-BF16 (the keys are bf16
  // already).
  block_attention(b, T, qkv, segs_.data(), nseg, cache.type(), cache.type() == kernels::KvType::bf16,
                  s_->attn.data(), threads);
  block_finish(b, T, x, *s_, threads);
}

Status Aggregator::forward(int frames, float* x, bool keep, KvCache& cache, float* const collected[4],
                           int threads) {
  const Arch& c = m_.arch();
  if (frames < 1 || frames > max_frames_)
    return Status::Error(
        strformat("aggregator: step of %d frames (this run state holds at most %d)", frames, max_frames_));
  KvCache::Step st;
  SURE_RETURN_IF_ERROR(cache.begin_step(frames, keep, &st));
  segs_.resize(cache.max_segments());
  // Temporal index: cached frames before this step (a non-keyframe takes the next keyframe's index).
  const int f0 = cache.cached_frames();
  const int half = c.head_dim() / 2;
  for (int i = 0; i < frames; ++i)
    rope3d_table(f0 + i, ph_, pw_, c.special_tokens(), cos3_.data() + static_cast<int64_t>(i) * P_ * half,
                 sin3_.data() + static_cast<int64_t>(i) * P_ * half);

  const int C = c.embed_dim;
  const int64_t T = static_cast<int64_t>(frames) * P_;
  const AggregatorW& w = m_.aggregator();
  auto collect = [&](int l, int half_index) {
    for (int j = 0; j < 4; ++j)
      if (c.selected_layers[j] == l)
        for (int64_t t = 0; t < T; ++t)
          std::memcpy(collected[j] + t * 2 * C + half_index * C, x + t * C, sizeof(float) * C);
  };
  for (int l = 0; l < c.depth; ++l) {
    frame_block(w.frame_blocks[l], frames, x, threads);
    collect(l, 0);
    global_block(l, w.global_blocks[l], frames, x, cache, st, threads);
    collect(l, 1);
  }
  cache.end_step(st);
  return Status::Ok();
}

}  // namespace sure
