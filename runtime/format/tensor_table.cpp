// The tensor table: the official LingBot-Map state-dict (names, shapes, order), plus the optional heads.
#include "runtime/format/tensor_table.h"

#include <cstring>

namespace sure {
namespace {

using Shape = std::vector<int64_t>;

class SpecList {
 public:
  explicit SpecList(std::vector<TensorSpec>* out) : out_(out) {}
  void add(const std::string& name, Shape shape, TensorRole role = TensorRole::param) {
    out_->push_back({name, std::move(shape), role});
  }
  void norm(const std::string& p, int64_t d) {  // LayerNorm weight + bias
    add(p + ".weight", {d});
    add(p + ".bias", {d});
  }
  void linear(const std::string& p, int64_t out, int64_t in) {
    add(p + ".weight", {out, in}, TensorRole::linear);
    add(p + ".bias", {out});
  }
  void conv(const std::string& p, int64_t out, int64_t in, int64_t k, bool bias = true) {
    add(p + ".weight", {out, in, k, k}, TensorRole::conv);
    if (bias) add(p + ".bias", {out});
  }

 private:
  std::vector<TensorSpec>* out_;
};

// DINO Block / aggregator Block / CameraBlock: the same layout, q/k norms only in the aggregator.
void block(SpecList& s, const std::string& p, int64_t dim, int64_t mlp, int64_t qk_norm_dim) {
  s.norm(p + ".norm1", dim);
  s.linear(p + ".attn.qkv", 3 * dim, dim);
  if (qk_norm_dim > 0) {
    s.norm(p + ".attn.q_norm", qk_norm_dim);
    s.norm(p + ".attn.k_norm", qk_norm_dim);
  }
  s.linear(p + ".attn.proj", dim, dim);
  s.add(p + ".ls1.gamma", {dim});
  s.norm(p + ".norm2", dim);
  s.linear(p + ".mlp.fc1", mlp, dim);
  s.linear(p + ".mlp.fc2", dim, mlp);
  s.add(p + ".ls2.gamma", {dim});
}

// DPTHead (VGGT design). output_dim > 0: the full head (output_conv1 F→F/2, output_conv2); 0: feature_only
// (output_conv1 F→F, no output_conv2), as in the sigma head.
void dpt(SpecList& s, const std::string& p, int64_t dim_in, int64_t f, const std::array<int, 4>& oc,
         int64_t output_dim) {
  s.norm(p + ".norm", dim_in);
  for (int k = 0; k < 4; ++k) s.conv(p + ".projects." + std::to_string(k), oc[k], dim_in, 1);
  s.add(p + ".resize_layers.0.weight", {oc[0], oc[0], 4, 4}, TensorRole::conv);  // ConvTranspose2d
  s.add(p + ".resize_layers.0.bias", {oc[0]});
  s.add(p + ".resize_layers.1.weight", {oc[1], oc[1], 2, 2}, TensorRole::conv);
  s.add(p + ".resize_layers.1.bias", {oc[1]});
  s.conv(p + ".resize_layers.3", oc[3], oc[3], 3);
  for (int k = 0; k < 4; ++k)
    s.conv(p + ".scratch.layer" + std::to_string(k + 1) + "_rn", f, oc[k], 3, false);
  for (int r = 1; r <= 4; ++r) {
    const std::string rn = p + ".scratch.refinenet" + std::to_string(r);
    s.conv(rn + ".out_conv", f, f, 1);
    for (int u = (r == 4 ? 2 : 1); u <= 2; ++u) {
      const std::string rcu = rn + ".resConfUnit" + std::to_string(u);
      s.conv(rcu + ".conv1", f, f, 3);
      s.conv(rcu + ".conv2", f, f, 3);
    }
  }
  if (output_dim > 0) {
    constexpr int64_t kHeadFeatures2 = 32;
    s.conv(p + ".scratch.output_conv1", f / 2, f, 3);
    s.conv(p + ".scratch.output_conv2.0", kHeadFeatures2, f / 2, 3);
    s.conv(p + ".scratch.output_conv2.2", output_dim, kHeadFeatures2, 1);
  } else {
    s.conv(p + ".scratch.output_conv1", f, f, 3);
  }
}

}  // namespace

TensorTable::TensorTable(const Arch& a) {
  SpecList s(&specs_);
  const int64_t E = a.embed_dim, De = a.dino.embed_dim, R = a.dino.num_registers, g = a.pos_grid();

  s.add("aggregator.camera_token", {1, 2, 1, E});
  s.add("aggregator.register_token", {1, 2, R, E});
  s.add("aggregator.scale_token", {1, 2, 1, E});
  const std::string pe = "aggregator.patch_embed";
  s.add(pe + ".cls_token", {1, 1, De});
  s.add(pe + ".pos_embed", {1, 1 + g * g, De});
  s.add(pe + ".register_tokens", {1, R, De});
  s.add(pe + ".mask_token", {1, De});
  s.conv(pe + ".patch_embed.proj", De, 3, a.patch_size);
  for (int i = 0; i < a.dino.depth; ++i)
    block(s, pe + ".blocks." + std::to_string(i), De, a.dino.mlp_hidden, 0);
  s.norm(pe + ".norm", De);
  for (const char* kind : {"frame_blocks", "global_blocks"})
    for (int i = 0; i < a.depth; ++i)
      block(s, std::string("aggregator.") + kind + "." + std::to_string(i), E, a.mlp_hidden, a.head_dim());

  const auto& c = a.camera_head;
  const int64_t C = c.dim;
  constexpr int64_t kPoseDim = 9;  // [t(3), quat(4), fov(2)]
  s.add("camera_head.empty_pose_tokens", {1, 1, kPoseDim});
  for (int i = 0; i < c.trunk_depth; ++i)
    block(s, "camera_head.trunk." + std::to_string(i), C, c.mlp_hidden, 0);
  s.norm("camera_head.token_norm", C);
  s.norm("camera_head.trunk_norm", C);
  s.linear("camera_head.embed_pose", C, kPoseDim);
  s.linear("camera_head.poseLN_modulation.1", 3 * C, C);
  s.linear("camera_head.pose_branch.fc1", C / 2, C);
  s.linear("camera_head.pose_branch.fc2", kPoseDim, C / 2);

  if (a.point_head) dpt(s, "point_head", 2 * E, a.dpt.features, a.dpt.out_channels, 4);
  dpt(s, "depth_head", 2 * E, a.dpt.features, a.dpt.out_channels, 2);

  if (a.sigma_head.present) {
    const auto& h = a.sigma_head;
    const std::string p = "sigma_head.";
    s.add(p + "cross_attn.gamma", {h.dim});
    s.norm(p + "cross_attn.norm_q", h.dim);
    s.norm(p + "cross_attn.norm_kv", h.dim);
    s.add(p + "cross_attn.cross_attn.in_proj_weight", {3 * int64_t{h.dim}, h.dim}, TensorRole::linear);
    s.add(p + "cross_attn.cross_attn.in_proj_bias", {3 * int64_t{h.dim}});
    s.linear(p + "cross_attn.cross_attn.out_proj", h.dim, h.dim);
    dpt(s, p + "dpt", h.dim, h.features, h.out_channels, 0);
    s.conv(p + "decoder.0", h.decoder_hidden, h.features, 3);
    s.conv(p + "decoder.2", 2, h.decoder_hidden, 1);
  }
  for (size_t i = 0; i < specs_.size(); ++i) index_.emplace(specs_[i].name, i);
}

const TensorSpec* TensorTable::find(std::string_view name) const {
  const auto it = index_.find(std::string(name));
  return it == index_.end() ? nullptr : &specs_[it->second];
}

Status TensorTable::check(const std::vector<TensorSpec>& have) const {
  std::unordered_map<std::string_view, const TensorSpec*> by_name;
  for (const auto& t : have)
    if (!by_name.emplace(t.name, &t).second)
      return Status::Error(strformat("duplicate tensor %s", t.name.c_str()));
  for (const auto& e : specs_) {
    const auto it = by_name.find(e.name);
    if (it == by_name.end())
      return Status::Error(strformat("missing tensor %s %s", e.name.c_str(), shape_str(e.shape).c_str()));
    if (it->second->shape != e.shape)
      return Status::Error(strformat("tensor %s has shape %s, the architecture needs %s", e.name.c_str(),
                                     shape_str(it->second->shape).c_str(), shape_str(e.shape).c_str()));
  }
  for (const auto& t : have)
    if (!find(t.name))
      return Status::Error(strformat("unexpected tensor %s %s (not part of the architecture)", t.name.c_str(),
                                     shape_str(t.shape).c_str()));
  return Status::Ok();
}

namespace {

// The rows of weight_dtype: a weight (TensorRole linear or conv) whose name starts with `prefix` is packed as
// `bf16` in bf16 mode and as `q8` in q8 mode; the first row that matches decides.
struct PrecisionRule {
  const char* prefix;
  DType bf16, q8;
};
constexpr PrecisionRule kPrecisionRules[] = {
    // DINO's patch embedding (a convolution run as a GEMM): bf16.
    {"aggregator.patch_embed.patch_embed.", DType::bf16, DType::bf16},
    // q8 mode keeps the first block of DINO, of the frame and of the global blocks in bf16: the q8 error is
    // spread over every block and layer, and the first blocks cost the most depth (their error runs through
    // every later layer). The measurements behind this choice: docs/precision.md, "Where the q8 error comes
    // from".
    {"aggregator.patch_embed.blocks.0.", DType::bf16, DType::bf16},
    {"aggregator.frame_blocks.0.", DType::bf16, DType::bf16},
    {"aggregator.global_blocks.0.", DType::bf16, DType::bf16},
    // DINO's and the aggregator's (frame and global blocks) Linear layers.
    {"aggregator.", DType::bf16, DType::q8},
    // The camera head: fp32 in bf16 mode (its AdaLN loop amplifies rounding, spec §3.1, as the official bf16
    // deployment keeps it). In q8 mode, the mode for small memories, bf16 except its trunk's MLPs (fc1, fc2:
    // most of its parameters), which are q8; the whole head in q8 costs too much pose accuracy. Memory and
    // accuracy of each choice: docs/precision.md. One row per trunk block (the full size has 4).
    {"camera_head.trunk.0.mlp.", DType::f32, DType::q8},
    {"camera_head.trunk.1.mlp.", DType::f32, DType::q8},
    {"camera_head.trunk.2.mlp.", DType::f32, DType::q8},
    {"camera_head.trunk.3.mlp.", DType::f32, DType::q8},
    {"camera_head.", DType::f32, DType::bf16},
    // The DPT heads' convolutions (the official bf16 deployment runs them under bf16 autocast). The network
    // packs a head's convolutions as one type (DptHead::load): keep each head's rows uniform.
    {"depth_head.", DType::bf16, DType::bf16},
    {"point_head.", DType::bf16, DType::bf16},
    // The sigma head: fp32 in every mode (FlowSigmaHead::load).
    {"sigma_head.", DType::f32, DType::f32},
};

}  // namespace

DType weight_dtype(const TensorSpec& t, Precision p) {
  if (t.role == TensorRole::param || p == Precision::fp32) return DType::f32;
  for (const PrecisionRule& r : kPrecisionRules)
    if (std::string_view(t.name).substr(0, std::strlen(r.prefix)) == r.prefix)
      return p == Precision::bf16 ? r.bf16 : r.q8;
  return DType::f32;
}

std::vector<TensorSpec> expected_tensors(const Arch& arch) {
  return TensorTable(arch).specs();
}

Status check_tensor_set(const Arch& arch, const std::vector<TensorSpec>& have) {
  return TensorTable(arch).check(have);
}

}  // namespace sure
