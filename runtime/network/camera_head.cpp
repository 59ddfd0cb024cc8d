#include "runtime/network/camera_head.h"

#include <algorithm>
#include <cmath>
#include <cstring>

#include "kernels/activation/activation.h"
#include "runtime/network/kv_cache.h"

namespace sure {

CameraHead::CameraHead(const Model& model, int max_step_frames, int max_cached, kernels::KvType cache_type)
    : m_(model), max_frames_(max_step_frames), max_cached_(max_cached), type_(cache_type) {
  const Arch& c = m_.arch();
  dim_ = c.camera_head.dim;
  heads_ = c.camera_head.num_heads;
  depth_ = c.camera_head.trunk_depth;
  iters_ = c.camera_head.iterations;
  row_ = kernels::kv_row_bytes(type_, heads_, dim_ / heads_);
  rows_ = static_cast<int64_t>(max_cached_) + max_frames_;
  const int64_t cache = static_cast<int64_t>(iters_) * depth_ * rows_ * row_;
  k_.reset(new uint8_t[cache]);
  v_.reset(new uint8_t[cache]);
  const int64_t S = max_frames_, D = dim_;
  pt_.resize(S * D);
  an_.resize(S * D);
  x_.resize(S * D);
  m_in_.resize(S * D);
  mod_.resize(S * 3 * D);
  y_.resize(S * D);
  h_.resize(S * D / 2);
  pred_.resize(S * 9);
  delta_.resize(S * 9);
  s_.reserve(S, dim_, c.camera_head.mlp_hidden);
}

void CameraHead::make_resident() {
  const size_t cache = static_cast<size_t>(cache_bytes() / 2);
  std::memset(k_.get(), 0, cache);
  std::memset(v_.get(), 0, cache);
}

int64_t CameraHead::cache_bytes() const {
  return 2 * static_cast<int64_t>(iters_) * depth_ * rows_ * row_;
}

int64_t CameraHead::workspace_bytes() const {
  return s_.bytes() + static_cast<int64_t>(pt_.size() * 5 + mod_.size() + h_.size() + pred_.size() * 2) * 4;
}

int64_t CameraHead::bytes_in_use() const {
  return 2 * static_cast<int64_t>(iters_) * depth_ * cached_ * row_;
}

Status CameraHead::forward(int frames, const float* tokens, int64_t ld, bool keep, float* pose_enc,
                           float* iters, int threads) {
  if (frames < 1 || frames > max_frames_)
    return Status::Error(strformat("camera head: step of %d frames (at most %d)", frames, max_frames_));
  if (keep && cached_ + frames > max_cached_)
    return Status::Error(
        strformat("camera head: %d cached frames exceed the limit of %d", cached_ + frames, max_cached_));
  const CameraHeadW& w = m_.camera_head();
  const int D = dim_, S = frames;

  layer_norm(w.token_norm, S, D, tokens, ld, pt_.data(), D, threads);
  layer_norm(w.adaln_norm, S, D, pt_.data(), D, an_.data(), D, threads);
  for (int it = 0; it < iters_; ++it) {
    // AdaLN modulation from the current estimate.
    if (it == 0) {
      for (int s = 0; s < S; ++s) std::memcpy(delta_.data() + s * 9, w.empty_pose.data(), sizeof(float) * 9);
      linear(w.embed_pose, S, delta_.data(), 9, m_in_.data(), D, threads);
    } else {
      linear(w.embed_pose, S, pred_.data(), 9, m_in_.data(), D, threads);
    }
    kernels::activate(kernels::Act::silu, m_in_.data(), static_cast<int64_t>(S) * D);
    linear(w.modulation, S, m_in_.data(), D, mod_.data(), 3 * D, threads);
    for (int s = 0; s < S; ++s) {
      const float* shift = mod_.data() + static_cast<int64_t>(s) * 3 * D;
      const float* scale = shift + D;
      const float* gate = shift + 2 * D;
      const float* a = an_.data() + static_cast<int64_t>(s) * D;
      const float* p = pt_.data() + static_cast<int64_t>(s) * D;
      float* x = x_.data() + static_cast<int64_t>(s) * D;
      for (int i = 0; i < D; ++i) {
        const float modulated = a[i] * (1.0f + scale[i]) + shift[i];
        x[i] = gate[i] * modulated + p[i];
      }
    }

    // Trunk: causal over frames through the (it, j) caches.
    for (int j = 0; j < depth_; ++j) {
      const BlockW& b = w.trunk[j];
      block_qkv(b, S, x_.data(), s_, threads);
      const float* qkv = s_.qkv.data();
      // The step's K/V after the kept frames (counted only when kept); attention over all of them.
      put_kv_rows(qkv + D, 3 * D, S, D, heads_, type_, cache(it, j, 0) + cached_ * row_);
      put_kv_rows(qkv + 2 * D, 3 * D, S, D, heads_, type_, cache(it, j, 1) + cached_ * row_);
      const kernels::KvSegment seg{cache(it, j, 0), cache(it, j, 1), cached_ + S,
                                   kernels::kv_ld_token(type_, heads_, D / heads_)};
      block_attention(b, S, qkv, &seg, 1, type_, false, s_.attn.data(), threads);
      block_finish(b, S, x_.data(), s_, threads);
    }

    // Pose branch and the running sum.
    layer_norm(w.trunk_norm, S, D, x_.data(), D, y_.data(), D, threads);
    linear(w.pose_fc1, S, y_.data(), D, h_.data(), D / 2, threads, kernels::Act::gelu);
    linear(w.pose_fc2, S, h_.data(), D / 2, delta_.data(), 9, threads);
    for (int i = 0; i < S * 9; ++i) pred_[i] = it == 0 ? delta_[i] : pred_[i] + delta_[i];
    for (int s = 0; s < S; ++s) {
      float out[9];
      for (int i = 0; i < 9; ++i) out[i] = i < 7 ? pred_[s * 9 + i] : std::max(pred_[s * 9 + i], 0.0f);
      if (iters) std::memcpy(iters + (static_cast<int64_t>(s) * iters_ + it) * 9, out, sizeof(out));
      if (it == iters_ - 1) std::memcpy(pose_enc + s * 9, out, sizeof(out));
    }
  }
  if (keep) cached_ += S;
  return Status::Ok();
}

}  // namespace sure
