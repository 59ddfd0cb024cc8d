// infer_arch: the architecture sizes a checkpoint's tensor shapes determine.
#include "runtime/format/arch.h"
#include "runtime/format/tensor_table.h"

namespace sure {
namespace {

constexpr int64_t kMaxValue = int64_t{1} << 30;
constexpr int kMaxCount = 4096;

// The table of an architecture with every optional head: the names and ranks of all tensors there can be.
Arch with_all_heads() {
  Arch a;
  a.point_head = true;
  a.sigma_head.present = true;
  return a;
}

class Inferrer {
 public:
  Inferrer(const TensorShapeLookup& lookup, Arch* a) : lookup_(lookup), a_(a), table_(with_all_heads()) {}

  // The shape of a required tensor, with the table's rank.
  Status shape(const std::string& name, const char* purpose, const std::vector<int64_t>** out) {
    const TensorSpec* spec = table_.find(name);
    SURE_CHECK(spec);  // the rules below name table tensors only
    const size_t rank = spec->shape.size();
    const auto* s = lookup_(name);
    if (!s) return Status::Error(strformat("missing tensor %s (needed to infer %s)", name.c_str(), purpose));
    if (s->size() != rank)
      return Status::Error(
          strformat("tensor %s has shape %s, expected rank %zu", name.c_str(), shape_str(*s).c_str(), rank));
    *out = s;
    return Status::Ok();
  }

  // Sets a field from a shape-derived value; a JSON-given value that differs is an error naming the tensor.
  Status set(const char* key, int* field, int64_t value, const std::string& tensor) {
    if (value < 1 || value > kMaxValue)
      return Status::Error(strformat("tensor %s gives %s = %lld, which is out of range", tensor.c_str(), key,
                                     static_cast<long long>(value)));
    if (a_->given.count(key) && *field != value)
      return Status::Error(strformat("arch JSON sets %s = %d but tensor %s implies %lld", key, *field,
                                     tensor.c_str(), static_cast<long long>(value)));
    *field = static_cast<int>(value);
    return Status::Ok();
  }

  // Sets a field from dim[axis] of a tensor.
  Status from(const char* key, int* field, const std::string& tensor, size_t axis) {
    const std::vector<int64_t>* s = nullptr;
    SURE_RETURN_IF_ERROR(shape(tensor, key, &s));
    return set(key, field, (*s)[axis], tensor);
  }

  // Heads from a fixed head_dim, unless the JSON fixes them (then they must divide the width).
  Status heads(const char* key, int* field, int dim, int head_dim, const std::string& tensor) {
    if (a_->given.count(key)) return Status::Ok();
    if (dim % head_dim != 0)
      return Status::Error(
          strformat("tensor %s: width %d is not a multiple of head_dim %d; give %s in --arch JSON",
                    tensor.c_str(), dim, head_dim, key));
    *field = dim / head_dim;
    return Status::Ok();
  }

  int count(const std::string& prefix, const std::string& suffix) const {
    int n = 0;
    while (n < kMaxCount && lookup_(prefix + std::to_string(n) + suffix)) ++n;
    return n;
  }

  Status depth(const char* key, int* field, const std::string& prefix, const std::string& suffix) {
    SURE_CHECK(table_.find(prefix + "0" + suffix));
    const int n = count(prefix, suffix);
    if (n == 0)
      return Status::Error(
          strformat("missing tensor %s0%s (needed to infer %s)", prefix.c_str(), suffix.c_str(), key));
    return set(key, field, n, prefix + "*" + suffix);
  }

  Status flag(const char* key, bool* field, const std::string& tensor) {
    SURE_CHECK(table_.find(tensor));
    const bool present = lookup_(tensor) != nullptr;
    if (a_->given.count(key) && *field != present)
      return Status::Error(strformat("arch JSON sets %s = %s but tensor %s is %s", key,
                                     *field ? "true" : "false", tensor.c_str(),
                                     present ? "present" : "absent"));
    *field = present;
    return Status::Ok();
  }

 private:
  const TensorShapeLookup& lookup_;
  Arch* a_;
  const TensorTable table_;
};

}  // namespace

Status infer_arch(const TensorShapeLookup& lookup, Arch* inout) {
  Arch a = *inout;
  Inferrer in(lookup, &a);
  const std::string pe = "aggregator.patch_embed.";

  SURE_RETURN_IF_ERROR(in.from("embed_dim", &a.embed_dim, "aggregator.camera_token", 3));
  SURE_RETURN_IF_ERROR(in.depth("depth", &a.depth, "aggregator.frame_blocks.", ".norm1.weight"));
  {
    const std::string qn = "aggregator.frame_blocks.0.attn.q_norm.weight";
    const std::vector<int64_t>* s = nullptr;
    SURE_RETURN_IF_ERROR(in.shape(qn, "num_heads", &s));
    if ((*s)[0] < 1 || a.embed_dim % (*s)[0] != 0)
      return Status::Error(strformat("tensor %s: head_dim %lld does not divide embed_dim %d", qn.c_str(),
                                     static_cast<long long>((*s)[0]), a.embed_dim));
    SURE_RETURN_IF_ERROR(in.set("num_heads", &a.num_heads, a.embed_dim / (*s)[0], qn));
  }
  SURE_RETURN_IF_ERROR(in.from("mlp_hidden", &a.mlp_hidden, "aggregator.frame_blocks.0.mlp.fc1.weight", 0));

  SURE_RETURN_IF_ERROR(in.from("dino.embed_dim", &a.dino.embed_dim, pe + "cls_token", 2));
  SURE_RETURN_IF_ERROR(in.depth("dino.depth", &a.dino.depth, pe + "blocks.", ".norm1.weight"));
  SURE_RETURN_IF_ERROR(in.heads("dino.num_heads", &a.dino.num_heads, a.dino.embed_dim, 64, pe + "cls_token"));
  SURE_RETURN_IF_ERROR(in.from("dino.num_registers", &a.dino.num_registers, pe + "register_tokens", 1));
  SURE_RETURN_IF_ERROR(in.from("dino.mlp_hidden", &a.dino.mlp_hidden, pe + "blocks.0.mlp.fc1.weight", 0));
  {
    const std::string proj = pe + "patch_embed.proj.weight";
    SURE_RETURN_IF_ERROR(in.from("patch_size", &a.patch_size, proj, 2));
    const std::string pos = pe + "pos_embed";
    const std::vector<int64_t>* s = nullptr;
    SURE_RETURN_IF_ERROR(in.shape(pos, "img_size", &s));
    const int64_t n = (*s)[1] - 1;
    int64_t g = 0;
    while (g * g < n && g < kMaxCount) ++g;
    if (n < 1 || g * g != n)
      return Status::Error(strformat("tensor %s has %lld patch positions, not a square grid", pos.c_str(),
                                     static_cast<long long>(n)));
    SURE_RETURN_IF_ERROR(in.set("img_size", &a.img_size, g * a.patch_size, pos));
  }

  auto& c = a.camera_head;
  SURE_RETURN_IF_ERROR(in.from("camera_head.dim", &c.dim, "camera_head.token_norm.weight", 0));
  SURE_RETURN_IF_ERROR(
      in.depth("camera_head.trunk_depth", &c.trunk_depth, "camera_head.trunk.", ".norm1.weight"));
  SURE_RETURN_IF_ERROR(
      in.heads("camera_head.num_heads", &c.num_heads, c.dim, 128, "camera_head.token_norm.weight"));
  SURE_RETURN_IF_ERROR(
      in.from("camera_head.mlp_hidden", &c.mlp_hidden, "camera_head.trunk.0.mlp.fc1.weight", 0));

  SURE_RETURN_IF_ERROR(in.from("dpt.features", &a.dpt.features, "depth_head.scratch.layer1_rn.weight", 0));
  for (int k = 0; k < 4; ++k)
    SURE_RETURN_IF_ERROR(in.from("dpt.out_channels", &a.dpt.out_channels[k],
                                 "depth_head.projects." + std::to_string(k) + ".weight", 0));
  SURE_RETURN_IF_ERROR(in.flag("point_head", &a.point_head, "point_head.norm.weight"));

  auto& s = a.sigma_head;
  SURE_RETURN_IF_ERROR(in.flag("sigma_head.present", &s.present, "sigma_head.cross_attn.gamma"));
  if (s.present) {
    SURE_RETURN_IF_ERROR(in.from("sigma_head.dim", &s.dim, "sigma_head.cross_attn.gamma", 0));
    SURE_RETURN_IF_ERROR(
        in.from("sigma_head.features", &s.features, "sigma_head.dpt.scratch.layer1_rn.weight", 0));
    for (int k = 0; k < 4; ++k)
      SURE_RETURN_IF_ERROR(in.from("sigma_head.out_channels", &s.out_channels[k],
                                   "sigma_head.dpt.projects." + std::to_string(k) + ".weight", 0));
    SURE_RETURN_IF_ERROR(
        in.from("sigma_head.decoder_hidden", &s.decoder_hidden, "sigma_head.decoder.0.weight", 0));
  }

  if (!a.given.count("selected_layers") && a.selected_layers.back() != a.depth - 1)
    return Status::Error(
        strformat("the checkpoint has depth %d (aggregator.frame_blocks.*): selected_layers cannot be "
                  "inferred from shapes, give them in --arch JSON",
                  a.depth));
  SURE_RETURN_IF_ERROR(validate_arch(a));
  *inout = std::move(a);
  return Status::Ok();
}

}  // namespace sure
