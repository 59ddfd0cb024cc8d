#include "runtime/network/model.h"

#include <cmath>
#include <utility>

#include "runtime/network/tensor_loader.h"

namespace sure {

bool parse_precision(std::string_view text, Precision* out) {
  if (text == "fp32")
    *out = Precision::fp32;
  else if (text == "bf16")
    *out = Precision::bf16;
  else if (text == "q8")
    *out = Precision::q8;
  else
    return false;
  return true;
}

const char* precision_name(Precision p) {
  return p == Precision::bf16 ? "bf16" : p == Precision::q8 ? "q8" : "fp32";
}

namespace {

using kernels::WType;

// The packed type of `weight` under precision p: the table's rule (weight_dtype).
WType packed_type(const TensorLoader& ld, const std::string& weight, Precision p) {
  const TensorSpec* s = ld.table().find(weight);
  const DType t = s ? weight_dtype(*s, p) : DType::f32;  // not in the table: the loader's error names it
  return t == DType::q8 ? WType::q8 : t == DType::bf16 ? WType::bf16 : WType::f32;
}

Status linear(TensorLoader& ld, const std::string& prefix, Precision p, LinearW* out) {
  return ld.linear(prefix, packed_type(ld, prefix + ".weight", p), out);
}

Status block(TensorLoader& ld, const std::string& p, int dim, int heads, int hidden, bool qk_norm, float eps,
             Precision prec, BlockW* b) {
  b->dim = dim;
  b->heads = heads;
  b->head_dim = dim / heads;
  b->hidden = hidden;
  SURE_RETURN_IF_ERROR(ld.norm(p + ".norm1", eps, &b->norm1));
  SURE_RETURN_IF_ERROR(ld.norm(p + ".norm2", eps, &b->norm2));
  SURE_RETURN_IF_ERROR(linear(ld, p + ".attn.qkv", prec, &b->qkv));
  if (qk_norm) {
    SURE_RETURN_IF_ERROR(ld.norm(p + ".attn.q_norm", 1e-5f, &b->q_norm));
    SURE_RETURN_IF_ERROR(ld.norm(p + ".attn.k_norm", 1e-5f, &b->k_norm));
  }
  SURE_RETURN_IF_ERROR(linear(ld, p + ".attn.proj", prec, &b->proj));
  SURE_RETURN_IF_ERROR(ld.vec(p + ".ls1.gamma", &b->ls1));
  SURE_RETURN_IF_ERROR(ld.vec(p + ".ls2.gamma", &b->ls2));
  SURE_RETURN_IF_ERROR(linear(ld, p + ".mlp.fc1", prec, &b->fc1));
  return linear(ld, p + ".mlp.fc2", prec, &b->fc2);
}

// The sizes the network's kernels assume, beyond validate_arch.
Status check_runnable(const Arch& a) {
  if (a.selected_layers.size() != 4)
    return Status::Error(strformat("arch: %zu selected layers, expected 4", a.selected_layers.size()));
  if (a.head_dim() != 64)
    return Status::Error(
        strformat("arch: aggregator head_dim %d (embed_dim %d / num_heads %d); the 3D RoPE "
                  "split [20,22,22] needs 64",
                  a.head_dim(), a.embed_dim, a.num_heads));
  if (a.dino.embed_dim != a.embed_dim)
    return Status::Error(
        strformat("arch: DINO width %d differs from the aggregator's %d", a.dino.embed_dim, a.embed_dim));
  const auto& cam = a.camera_head;
  if (cam.dim != 2 * a.embed_dim)
    return Status::Error(
        strformat("arch: camera head dim %d, expected 2 * embed_dim = %d", cam.dim, 2 * a.embed_dim));
  if (cam.dim % cam.num_heads != 0)
    return Status::Error(
        strformat("arch: camera head dim %d not divisible by %d heads", cam.dim, cam.num_heads));
  return Status::Ok();
}

}  // namespace

Status Model::open(const std::string& path, Precision precision, std::unique_ptr<Model>* out) {
  auto m = std::unique_ptr<Model>(new Model());
  SURE_RETURN_IF_ERROR(WeightsFile::open(path, &m->file_));
  m->precision_ = precision;
  Status st = m->load();
  if (!st.ok()) return Status::Error(path + ": " + st.message());
  SURE_RETURN_IF_ERROR(m->file_.check_rest());  // the tensors the network does not read
  m->file_.release_all();  // everything is copied or packed: the file's pages need not stay resident
  *out = std::move(m);
  return Status::Ok();
}

Status Model::load() {
  const Arch& a = file_.arch();
  SURE_RETURN_IF_ERROR(check_runnable(a));
  // Each weight packed as the table's precision rule says (weight_dtype).
  const Precision prec = precision_;
  TensorLoader ld(tensor_source(file_), a);

  // DINOv2.
  const std::string d = "aggregator.patch_embed.";
  const auto& dn = a.dino;
  SURE_RETURN_IF_ERROR(linear(ld, d + "patch_embed.proj", prec, &dino_.patch_embed));
  SURE_RETURN_IF_ERROR(ld.vec(d + "cls_token", &dino_.cls));
  SURE_RETURN_IF_ERROR(ld.vec(d + "pos_embed", &dino_.pos_embed));
  SURE_RETURN_IF_ERROR(ld.vec(d + "register_tokens", &dino_.registers));
  dino_.blocks.resize(dn.depth);
  for (int i = 0; i < dn.depth; ++i)
    SURE_RETURN_IF_ERROR(block(ld, d + "blocks." + std::to_string(i), dn.embed_dim, dn.num_heads,
                               dn.mlp_hidden, false, 1e-6f, prec, &dino_.blocks[i]));
  SURE_RETURN_IF_ERROR(ld.norm(d + "norm", 1e-6f, &dino_.norm));

  // Aggregator.
  SURE_RETURN_IF_ERROR(ld.vec("aggregator.camera_token", &agg_.camera_token));
  SURE_RETURN_IF_ERROR(ld.vec("aggregator.register_token", &agg_.register_token));
  SURE_RETURN_IF_ERROR(ld.vec("aggregator.scale_token", &agg_.scale_token));
  agg_.frame_blocks.resize(a.depth);
  agg_.global_blocks.resize(a.depth);
  for (int i = 0; i < a.depth; ++i) {
    const std::string si = std::to_string(i);
    SURE_RETURN_IF_ERROR(block(ld, "aggregator.frame_blocks." + si, a.embed_dim, a.num_heads, a.mlp_hidden,
                               true, 1e-5f, prec, &agg_.frame_blocks[i]));
    SURE_RETURN_IF_ERROR(block(ld, "aggregator.global_blocks." + si, a.embed_dim, a.num_heads, a.mlp_hidden,
                               true, 1e-5f, prec, &agg_.global_blocks[i]));
  }

  // Camera head.
  const auto& ch = a.camera_head;
  const std::string h = "camera_head.";
  SURE_RETURN_IF_ERROR(ld.vec(h + "empty_pose_tokens", &cam_.empty_pose));
  SURE_RETURN_IF_ERROR(linear(ld, h + "embed_pose", prec, &cam_.embed_pose));
  SURE_RETURN_IF_ERROR(linear(ld, h + "poseLN_modulation.1", prec, &cam_.modulation));
  SURE_RETURN_IF_ERROR(ld.norm(h + "token_norm", 1e-5f, &cam_.token_norm));
  SURE_RETURN_IF_ERROR(ld.norm(h + "trunk_norm", 1e-5f, &cam_.trunk_norm));
  cam_.adaln_norm.eps = 1e-6f;  // elementwise_affine=False
  cam_.trunk.resize(ch.trunk_depth);
  for (int i = 0; i < ch.trunk_depth; ++i)
    SURE_RETURN_IF_ERROR(block(ld, h + "trunk." + std::to_string(i), ch.dim, ch.num_heads, ch.mlp_hidden,
                               false, 1e-5f, prec, &cam_.trunk[i]));
  SURE_RETURN_IF_ERROR(linear(ld, h + "pose_branch.fc1", prec, &cam_.pose_fc1));
  SURE_RETURN_IF_ERROR(linear(ld, h + "pose_branch.fc2", prec, &cam_.pose_fc2));
  packed_bytes_ = ld.bytes();

  // Heads.
  // The depth head's convolutions as one type (the table's rows keep a head uniform); the sigma head fp32.
  SURE_RETURN_IF_ERROR(DptHead::load(ld, "depth_head.", a, &dpt_, DptMode::depth,
                                     packed_type(ld, "depth_head.scratch.output_conv1.weight", prec)));
  packed_bytes_ += dpt_.weight_bytes();
  if (FlowSigmaHead::present(file_)) {
    SURE_RETURN_IF_ERROR(FlowSigmaHead::load(ld, "sigma_head.", a, &sigma_));
    packed_bytes_ += sigma_.weight_bytes();
  }
  return Status::Ok();
}

}  // namespace sure
