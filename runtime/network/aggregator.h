// The alternating-attention trunk of LingBot-Map (aggregator/stream.py, layers/block.py; spec §1.4–2.4): per
// step of S frames (S = n in phase 1 or a full-attention window, 1 when streaming)
//   tokens = [camera, registers, scale, DINO patches] per frame        special-token variants: see
//   special_tokens for l in 0..depth−1:
//     frame_block[l]   attention inside each frame, qk-norm, 2D RoPE
//     global_block[l]  qk-norm, 3D RoPE at temporal index f, K/V into the KV cache, attention over the
//                      geometric context (scale frames, window, trajectory specials; kv_cache.h)
//     if l is selected: collected[j] = frame output ‖ global output                       [S·P, 2·dim]
// An Aggregator is one run state (buffers, RoPE tables) for one resolution and a maximum step size; its block
// scratch is the session's (shared with DINO, which never runs at the same time).
#pragma once

#include <cstdint>
#include <vector>

#include "kernels/attention/attention.h"
#include "runtime/network/kv_cache.h"
#include "runtime/network/model.h"
#include "runtime/network/transformer_block.h"

namespace sure {

// The `special` tokens [special, dim] of a frame whose index among cached frames (this step's included) is g:
// camera and registers take variant 0 iff g == 0 (the world frame); scale takes variant 0 iff g <
// scale_frames.
void special_tokens(const Model& model, int g, int scale_frames, float* out);

class Aggregator {
 public:
  // self_kv: the frame blocks' K/V type in self_attention (f32, or q8 in the q8 mode).
  Aggregator(const Model& model, int ph, int pw, int max_step_frames, BlockScratch* scratch,
             kernels::KvType self_kv);

  // tokens [S·P, dim]: embedded tokens in, last block's output out. Plans the step in `cache` (kept frames
  // are appended; keep = false only for a single non-keyframe), runs every block, closes the step.
  // collected[j] is [S·P, 2·dim] row-major.
  Status forward(int frames, float* tokens, bool keep, KvCache& cache, float* const collected[4],
                 int threads);

  // Re-sizes the RoPE tables for steps of at most `max_step_frames` (after phase 1: 1), freeing the rest,
  // and grows the scratch to such a step (the caller re-makes it first to shrink it).
  void set_max_step(int max_step_frames);

  int tokens_per_frame() const { return P_; }
  int64_t bytes() const;  // its own buffers (not the shared scratch)

 private:
  void frame_block(const BlockW& b, int frames, float* x, int threads);
  void global_block(int layer, const BlockW& b, int frames, float* x, KvCache& cache, const KvCache::Step& st,
                    int threads);

  const Model& m_;
  int ph_, pw_, P_, max_frames_;
  std::vector<float> cos2_, sin2_;  // [P, head_dim/2] frame-block RoPE (fixed per grid)
  std::vector<float> cos3_, sin3_;  // [max_frames·P, head_dim/2] global-block RoPE of the current step
  BlockScratch* s_;
  kernels::KvType self_kv_;
  std::vector<kernels::KvSegment> segs_;
};

}  // namespace sure
