// The causal camera head of LingBot-Map (heads/camera_head.py CameraCausalHead; spec §3.1), fp32 throughout:
//   pt = token_norm(camera token of the last collected layer)                       [S, D]
//   for it in 0..I−1:
//     shift, scale, gate = Linear(SiLU(embed_pose(it == 0 ? empty_pose : pred)))
//     x = gate ⊙ (adaln_norm(pt) ⊙ (1 + scale) + shift) + pt
//     x = trunk(x)     4 blocks; attention over frames through the (it, block) camera cache + the step itself
//     pred = (it == 0 ? 0 : pred) + pose_branch(trunk_norm(x))                       running pre-activation
//     sum out_it = [pred[0:7], relu(pred[7:9])]
// Each (iteration, block) keeps the K/V of every kept frame's camera token and never evicts, in the cache's
// type (fp32, or q8 beside a q8 KV cache: StreamingSession); a step that is not kept (non-keyframe) is
// written after the kept frames, attends, and is not counted. One CameraHead is one run state.
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

#include "kernels/attention/attention.h"
#include "runtime/network/model.h"
#include "runtime/network/transformer_block.h"

namespace sure {

class CameraHead {
 public:
  // max_step_frames: largest S per call; max_cached: kept frames over the stream (cache capacity);
  // cache_type: the K/V cache's storage.
  CameraHead(const Model& model, int max_step_frames, int max_cached, kernels::KvType cache_type);

  // tokens: the S camera tokens [S, D] with row stride ld. pose_enc [S, 9]; iters [S, I, 9] or null.
  Status forward(int frames, const float* tokens, int64_t ld, bool keep, float* pose_enc, float* iters,
                 int threads);

  void reset() { cached_ = 0; }
  void make_resident();  // writes every page of the caches (KvCache::make_resident)
  int cached() const { return cached_; }
  int64_t cache_bytes() const;      // the K/V caches, reserved (pages touched only when written)
  int64_t bytes_in_use() const;     // of the caches, held by the cached frames
  int64_t workspace_bytes() const;  // the activation buffers

 private:
  // The (it, j) cache's K (v = 0) or V rows: max_cached_ kept frames, then max_frames_ rows for a step that
  // is not kept.
  uint8_t* cache(int it, int j, int v) const {
    return (v ? v_ : k_).get() + (static_cast<int64_t>(it) * depth_ + j) * rows_ * row_;
  }

  const Model& m_;
  int dim_, heads_, depth_, iters_, max_frames_, max_cached_;
  kernels::KvType type_;
  int64_t row_, rows_;  // bytes per token row; rows per (it, j)
  int cached_ = 0;
  std::unique_ptr<uint8_t[]> k_, v_;  // [iters][depth][rows_] rows, touched only when written
  std::vector<float> pt_, an_, x_, m_in_, mod_, y_, h_, pred_, delta_;
  BlockScratch s_;
};

}  // namespace sure
