// DINOv2 ViT with registers, the per-frame patch embedding of LingBot-Map (layers/vision_transformer.py; spec
// §1.2–1.3):
//   x   = (rgb − ImageNet mean) / std                          [3, H, W]   (preprocess.h to_model_input)
//   tok = [cls + pos[0], registers (no pos), conv14×14(x) + pos[1:]]    (conv as a GEMM over 14×14 patches)
//   tok = blocks(tok) (LN eps 1e-6, LayerScale, no qk-norm);   out = norm(tok)[1 + R:]   (x_norm_patchtokens)
// pos[1:] is the pos_grid² patch embedding resampled to ph×pw with torch's antialiased bicubic, once per
// Dino. A Dino is one run state (buffers for one frame); the Model it reads is shared, and so is the block
// scratch (the session's, also the aggregator's: they never run at once).
#pragma once

#include <cstdint>
#include <vector>

#include "runtime/network/model.h"
#include "runtime/network/transformer_block.h"

namespace sure {

class Dino {
 public:
  // height, width multiples of the patch size; `scratch` grown to one frame's tokens, used by forward();
  // self_kv: the blocks' K/V type in self_attention (f32, or q8 in the q8 mode).
  Dino(const Model& model, int height, int width, BlockScratch* scratch, kernels::KvType self_kv);
  void reserve_scratch() const;  // grows the scratch to one frame's tokens again (after it was re-made)

  // chw [3, H, W] ImageNet-normalised (to_model_input). patch_tokens [ph*pw, dim] with row stride ld.
  // descriptor [dim]: the mean of block arch().descriptor_block()'s patch tokens, L2-normalised (null to
  // skip).
  void forward(const float* chw, float* patch_tokens, int64_t ld, float* descriptor, int threads);

  const std::vector<float>& pos_embed() const { return pos_; }  // [1 + ph*pw, dim], row 0 = cls
  int64_t bytes() const;                                        // its own buffers (not the shared scratch)

 private:
  const Model& m_;
  int h_, w_, ph_, pw_, tokens_;
  std::vector<float> pos_;      // [1 + ph*pw, dim]
  std::vector<float> patches_;  // [ph*pw, 3*patch*patch] normalised pixels, (c, ky, kx) per row
  std::vector<float> x_;        // [tokens, dim]
  BlockScratch* s_;
  kernels::KvType self_kv_;
};

}  // namespace sure
