// The LingBot-Map network's weights, loaded once from a .surew file: every linear layer packed for the GEMM
// (fp32, or in bf16 / q8 mode the type the precision rule weight_dtype gives each tensor), norms, gammas and
// tokens as fp32 copies, and the DPT / sigma heads. A Model is immutable
// after open() and may be shared by any number of sessions on any threads (streaming and window runs at
// once).
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "runtime/format/arch.h"
#include "runtime/format/status.h"
#include "runtime/format/weights_file.h"
#include "runtime/network/dpt_head.h"
#include "runtime/network/sigma_head.h"
#include "runtime/network/transformer_block.h"

namespace sure {

// Precision (runtime/format/tensor_table.h): fp32; bf16: DINO's and the aggregator's weights, the depth
// head's convolutions and the KV cache in bf16; q8: the KV cache in q8 (SessionOptions::kv_type) and the
// weights as weight_dtype() says (DINO's and the aggregator's linear layers in q8, int8 GEMM).
bool parse_precision(std::string_view text, Precision* out);  // "fp32" | "bf16" | "q8"
const char* precision_name(Precision p);

struct DinoW {
  LinearW patch_embed;           // [dino.embed_dim, 3*patch*patch] (conv OIHW flattened: c, ky, kx)
  std::vector<float> cls;        // [dino.embed_dim]
  std::vector<float> pos_embed;  // [1 + pos_grid², dino.embed_dim]
  std::vector<float> registers;  // [dino.num_registers, dino.embed_dim]
  std::vector<BlockW> blocks;    // dino.depth, LN eps 1e-6, LayerScale, no qk-norm
  LayerNormW norm;               // [dino.embed_dim] eps 1e-6
};

struct AggregatorW {
  std::vector<float> camera_token;    // [2, embed_dim]            variant 0 | variant 1
  std::vector<float> register_token;  // [2, registers, embed_dim]
  std::vector<float> scale_token;     // [2, embed_dim]
  std::vector<BlockW> frame_blocks;   // depth, qk-norm, 2D RoPE
  std::vector<BlockW> global_blocks;  // depth, qk-norm, 3D RoPE
};

struct CameraHeadW {
  std::vector<float> empty_pose;                  // [9]
  LinearW embed_pose;                             // [dim, 9]  (dim = camera_head.dim)
  LinearW modulation;                             // [3*dim, dim]  (after SiLU): shift | scale | gate
  LayerNormW token_norm, trunk_norm, adaln_norm;  // [dim]; adaln_norm non-affine eps 1e-6
  std::vector<BlockW> trunk;                      // trunk_depth, heads of 128, no qk-norm, no RoPE
  LinearW pose_fc1;                               // [dim/2, dim]
  LinearW pose_fc2;                               // [9, dim/2]
};

class Model {
 public:
  // Opens and validates the weights file and packs every weight as weight_dtype(tensor, precision) says.
  static Status open(const std::string& path, Precision precision, std::unique_ptr<Model>* out);

  // The blueprint the forward passes read: the file's architecture (checked at open to be one the network
  // runs: aggregator head_dim 64, DINO as wide as the aggregator, camera head 2× as wide).
  const Arch& arch() const { return file_.arch(); }
  Precision precision() const { return precision_; }
  const DinoW& dino() const { return dino_; }
  const AggregatorW& aggregator() const { return agg_; }
  const CameraHeadW& camera_head() const { return cam_; }
  const DptHead& depth_head() const { return dpt_; }
  const FlowSigmaHead* sigma_head() const { return sigma_.loaded() ? &sigma_ : nullptr; }
  int64_t file_bytes() const { return file_.file_bytes(); }
  const WeightsFile& weights() const { return file_; }
  int64_t packed_bytes() const { return packed_bytes_; }  // packed GEMM weights + fp32 copies held

 private:
  Status load();
  WeightsFile file_;
  Precision precision_ = Precision::fp32;
  DinoW dino_;
  AggregatorW agg_;
  CameraHeadW cam_;
  DptHead dpt_;
  FlowSigmaHead sigma_;
  int64_t packed_bytes_ = 0;
};

}  // namespace sure
