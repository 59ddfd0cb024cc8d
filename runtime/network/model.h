// The LingBot-Map network's weights, loaded once from a .surew file: every linear layer packed for the GEMM
// (fp32, or bf16 / q8 for the aggregator — DINO, frame and global blocks — in bf16 / q8 mode; the camera head
// is always fp32), norms, gammas and tokens as fp32 copies, and the DPT / sigma heads. A Model is immutable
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

// fp32; bf16: DINO's and the aggregator's weights, the depth head's convolutions and the KV cache in bf16;
// q8: as bf16, but DINO's and the aggregator's linear layers (not the patch embedding) in q8 (int8 GEMM,
// kernels/gemm/gemm.h). The camera head is fp32 in every mode.
enum class Precision : uint8_t { fp32, bf16, q8 };
bool parse_precision(std::string_view text, Precision* out);  // "fp32" | "bf16" | "q8"
const char* precision_name(Precision p);

// The blueprint the forward passes read (derived from the file's Arch and tensor shapes).
struct ModelConfig {
  int patch = 14;
  // DINOv2 patch embedding.
  int dino_dim = 1024, dino_depth = 24, dino_heads = 16, dino_registers = 4, dino_hidden = 4096;
  int pos_grid = 37;         // pos_embed covers pos_grid × pos_grid patches (+ cls)
  int descriptor_block = 6;  // DINO block whose patch tokens give the retrieval descriptor
  // Aggregator.
  int dim = 1024, heads = 16, head_dim = 64, depth = 24, hidden = 4096;
  int registers = 4;  // aggregator register tokens; special tokens = 1 + registers + 1
  std::array<int, 4> selected{4, 11, 17, 23};
  // Camera head.
  int cam_dim = 2048, cam_heads = 16, cam_depth = 4, cam_hidden = 8192, cam_iters = 4;
  int special() const { return registers + 2; }
};

struct DinoW {
  LinearW patch_embed;           // [dino_dim, 3*patch*patch] (conv OIHW flattened: c, ky, kx)
  std::vector<float> cls;        // [dino_dim]
  std::vector<float> pos_embed;  // [1 + pos_grid², dino_dim]
  std::vector<float> registers;  // [dino_registers, dino_dim]
  std::vector<BlockW> blocks;    // dino_depth, LN eps 1e-6, LayerScale, no qk-norm
  LayerNormW norm;               // [dino_dim] eps 1e-6
};

struct AggregatorW {
  std::vector<float> camera_token;    // [2, dim]            variant 0 | variant 1
  std::vector<float> register_token;  // [2, registers, dim]
  std::vector<float> scale_token;     // [2, dim]
  std::vector<BlockW> frame_blocks;   // depth, qk-norm, 2D RoPE
  std::vector<BlockW> global_blocks;  // depth, qk-norm, 3D RoPE
};

struct CameraHeadW {
  std::vector<float> empty_pose;                  // [9]
  LinearW embed_pose;                             // [cam_dim, 9]
  LinearW modulation;                             // [3*cam_dim, cam_dim]  (after SiLU): shift | scale | gate
  LayerNormW token_norm, trunk_norm, adaln_norm;  // [cam_dim]; adaln_norm non-affine eps 1e-6
  std::vector<BlockW> trunk;                      // cam_depth, heads of 128, no qk-norm, no RoPE
  LinearW pose_fc1;                               // [cam_dim/2, cam_dim]
  LinearW pose_fc2;                               // [9, cam_dim/2]
};

class Model {
 public:
  // Opens and validates the weights file and packs every weight; `precision` picks the aggregator's weights.
  static Status open(const std::string& path, Precision precision, std::unique_ptr<Model>* out);

  const ModelConfig& config() const { return cfg_; }
  Precision precision() const { return precision_; }
  const Arch& arch() const { return file_.arch(); }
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
  ModelConfig cfg_;
  DinoW dino_;
  AggregatorW agg_;
  CameraHeadW cam_;
  DptHead dpt_;
  FlowSigmaHead sigma_;
  int64_t packed_bytes_ = 0;
};

}  // namespace sure
