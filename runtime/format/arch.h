// The LingBot-Map architecture blueprint (official defaults), its JSON form, and shape inference from a
// checkpoint's tensors. The tensors an architecture requires are in tensor_table.h. The network runs on this
// struct directly (Model::arch()).
//
// The JSON form (all keys optional; also stored in every .surew header) is
//   {"embed_dim":1024,"num_heads":16,"depth":24,"selected_layers":[4,11,17,23],"patch_size":14,"img_size":518,
//    "dino":{"embed_dim":1024,"depth":24,"num_heads":16,"num_registers":4},
//    "camera_head":{"dim":2048,"num_heads":16,"trunk_depth":4,"iterations":4},
//    "dpt":{"features":256,"out_channels":[256,512,1024,1024]},"sigma_head":{"num_heads":8}}
// plus these extensions, normally inferred from shapes: "mlp_hidden" (top level, dino, camera_head),
// "point_head" (bool), "sigma_head":{"present","dim","features","out_channels","decoder_hidden"}.
#pragma once

#include <algorithm>
#include <array>
#include <cstdint>
#include <functional>
#include <set>
#include <string>
#include <string_view>
#include <vector>

#include "runtime/format/status.h"

namespace sure {

struct DinoArch {
  int embed_dim = 1024, depth = 24, num_heads = 16, num_registers = 4;
  int mlp_hidden = 4096;  // fc1 rows; 4 * embed_dim in the official model
};

struct CameraHeadArch {
  int dim = 2048;  // = 2 * aggregator embed_dim (the camera token of frame ‖ global output)
  int num_heads = 16, trunk_depth = 4, iterations = 4;
  int mlp_hidden = 8192;  // 4 * dim
};

struct DptArch {
  int features = 256;
  std::array<int, 4> out_channels{256, 512, 1024, 1024};
};

// SURE-Map FlowSigmaHead (tensors under "sigma_head."); present only in merged files.
struct SigmaHeadArch {
  bool present = false;
  int num_heads = 8;  // not visible in the shapes: JSON only
  int dim = 2048;     // cross-attention width = 2 * embed_dim
  int features = 256;
  std::array<int, 4> out_channels{256, 512, 1024, 1024};
  int decoder_hidden = 32;
};

struct Arch {
  // Aggregator (frame/global alternating blocks).
  int embed_dim = 1024, num_heads = 16, depth = 24;
  int mlp_hidden = 4096;                            // 4 * embed_dim
  std::vector<int> selected_layers{4, 11, 17, 23};  // 4 strictly increasing block indices < depth
  int patch_size = 14, img_size = 518;              // pos_embed covers (img_size/patch_size)^2 patches
  DinoArch dino;
  CameraHeadArch camera_head;
  DptArch dpt;
  bool point_head = false;  // stage-1 checkpoints only; output 4 channels
  SigmaHeadArch sigma_head;

  // Keys (dotted paths such as "dino.depth") set explicitly by arch_from_json; infer_arch treats them as
  // fixed and reports a contradicting tensor shape as an error. Not serialised.
  std::set<std::string> given;

  int head_dim() const { return embed_dim / num_heads; }
  int pos_grid() const { return img_size / patch_size; }  // 37
  // Aggregator tokens before the patches: camera, the registers (as many as DINO's), scale.
  int special_tokens() const { return dino.num_registers + 2; }
  // The DINO block whose patch tokens give the retrieval descriptor.
  int descriptor_block() const { return std::min(dino.depth - 1, dino.depth / 4); }
};

// Parses the JSON form onto *base (keys not present keep base's values). Unknown keys are errors. Sizes
// changed in the JSON also move the values derived from them unless given too (e.g. embed_dim → mlp_hidden,
// camera_head.dim). Does not call validate_arch (a partial JSON may only be valid once infer_arch has run).
Status arch_from_json(std::string_view json, Arch* base);
std::string arch_to_json(const Arch&);  // every field, one line

// Sanity: positive sizes within limits, divisibility (dims by heads), selected layers in range, and so on.
Status validate_arch(const Arch&);

// Shape of a tensor by name, or null if there is no such tensor.
using TensorShapeLookup = std::function<const std::vector<int64_t>*(std::string_view name)>;

// Infers everything the shapes determine (dims, depths, heads from head_dim 64 / 128, mlp sizes, registers,
// patch size, pos-embed grid, DPT channels, point head, sigma head sizes) starting from *inout. A value in
// inout->given that a shape contradicts is an error naming the tensor. Does not check the full tensor list:
// compare against the TensorTable for that. The tensors it reads, and their ranks, are the table's.
Status infer_arch(const TensorShapeLookup& lookup, Arch* inout);

int64_t numel(const std::vector<int64_t>& shape);          // product; 1 for a scalar
std::string shape_str(const std::vector<int64_t>& shape);  // "[1, 2, 3]"

}  // namespace sure
