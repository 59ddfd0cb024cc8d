#include "runtime/network/model.h"

#include <cmath>
#include <utility>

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

// Reads tensors by official name, checking shapes, and packs them; every error names the tensor.
class Loader {
 public:
  Loader(const WeightsFile& f, int64_t* bytes) : f_(f), bytes_(bytes) {}

  Status view(const std::string& name, const std::vector<int64_t>& shape, const TensorView** out) const {
    const TensorView* t = f_.find(name);
    if (!t) return Status::Error(strformat("weights: tensor %s is missing", name.c_str()));
    if (t->shape != shape)
      return Status::Error(strformat("weights: tensor %s has shape %s, expected %s", name.c_str(),
                                     shape_str(t->shape).c_str(), shape_str(shape).c_str()));
    *out = t;
    return Status::Ok();
  }

  Status vec(const std::string& name, const std::vector<int64_t>& shape, std::vector<float>* out) const {
    const TensorView* t = nullptr;
    SURE_RETURN_IF_ERROR(view(name, shape, &t));
    *out = to_f32(*t);
    f_.release(*t);
    *bytes_ += static_cast<int64_t>(out->size()) * 4;
    return Status::Ok();
  }

  // `prefix`.weight with the given shape (rows = out, the rest flattened to in) and `prefix`.bias [out].
  Status linear(const std::string& prefix, const std::vector<int64_t>& wshape, WType type, LinearW* l) const {
    const TensorView* w = nullptr;
    SURE_RETURN_IF_ERROR(view(prefix + ".weight", wshape, &w));
    const int out = static_cast<int>(wshape[0]);
    const int in = static_cast<int>(numel(wshape) / out);
    if (type == WType::bf16 && w->dtype == DType::bf16) {
      l->w = kernels::PackedMatrix::pack_bf16(static_cast<const uint16_t*>(w->data), in, out, in);
    } else {
      const std::vector<float> f = to_f32(*w);
      l->w = kernels::PackedMatrix::pack(f.data(), in, out, in, type);
    }
    f_.release(*w);
    *bytes_ += l->w.bytes();
    l->in = in;
    l->out = out;
    return vec(prefix + ".bias", {out}, &l->b);
  }

  Status norm(const std::string& prefix, int dim, float eps, LayerNormW* n) const {
    n->eps = eps;
    SURE_RETURN_IF_ERROR(vec(prefix + ".weight", {dim}, &n->w));
    return vec(prefix + ".bias", {dim}, &n->b);
  }

  Status block(const std::string& p, int dim, int heads, int hidden, bool qk_norm, float eps, WType type,
               BlockW* b) const {
    b->dim = dim;
    b->heads = heads;
    b->head_dim = dim / heads;
    b->hidden = hidden;
    SURE_RETURN_IF_ERROR(norm(p + ".norm1", dim, eps, &b->norm1));
    SURE_RETURN_IF_ERROR(norm(p + ".norm2", dim, eps, &b->norm2));
    SURE_RETURN_IF_ERROR(linear(p + ".attn.qkv", {3 * dim, dim}, type, &b->qkv));
    if (qk_norm) {
      SURE_RETURN_IF_ERROR(norm(p + ".attn.q_norm", b->head_dim, 1e-5f, &b->q_norm));
      SURE_RETURN_IF_ERROR(norm(p + ".attn.k_norm", b->head_dim, 1e-5f, &b->k_norm));
    }
    SURE_RETURN_IF_ERROR(linear(p + ".attn.proj", {dim, dim}, type, &b->proj));
    SURE_RETURN_IF_ERROR(vec(p + ".ls1.gamma", {dim}, &b->ls1));
    SURE_RETURN_IF_ERROR(vec(p + ".ls2.gamma", {dim}, &b->ls2));
    SURE_RETURN_IF_ERROR(linear(p + ".mlp.fc1", {hidden, dim}, type, &b->fc1));
    return linear(p + ".mlp.fc2", {dim, hidden}, type, &b->fc2);
  }

 private:
  const WeightsFile& f_;
  int64_t* bytes_;
};

}  // namespace

Status Model::open(const std::string& path, Precision precision, std::unique_ptr<Model>* out) {
  auto m = std::unique_ptr<Model>(new Model());
  SURE_RETURN_IF_ERROR(WeightsFile::open(path, &m->file_));
  m->precision_ = precision;
  Status st = m->load();
  if (!st.ok()) return Status::Error(path + ": " + st.message());
  m->file_.release_all();  // everything is copied or packed: the file's pages need not stay resident
  *out = std::move(m);
  return Status::Ok();
}

Status Model::load() {
  const Arch& a = file_.arch();
  ModelConfig& c = cfg_;
  c.patch = a.patch_size;
  c.dino_dim = a.dino.embed_dim;
  c.dino_depth = a.dino.depth;
  c.dino_heads = a.dino.num_heads;
  c.dino_registers = a.dino.num_registers;
  c.dino_hidden = a.dino.mlp_hidden;
  c.pos_grid = a.pos_grid();
  c.descriptor_block = std::min(c.dino_depth - 1, c.dino_depth / 4);
  c.dim = a.embed_dim;
  c.heads = a.num_heads;
  c.head_dim = a.head_dim();
  c.depth = a.depth;
  c.hidden = a.mlp_hidden;
  c.registers = a.dino.num_registers;
  if (a.selected_layers.size() != 4)
    return Status::Error(strformat("arch: %zu selected layers, expected 4", a.selected_layers.size()));
  for (int j = 0; j < 4; ++j) c.selected[j] = a.selected_layers[j];
  c.cam_dim = a.camera_head.dim;
  c.cam_heads = a.camera_head.num_heads;
  c.cam_depth = a.camera_head.trunk_depth;
  c.cam_hidden = a.camera_head.mlp_hidden;
  c.cam_iters = a.camera_head.iterations;
  if (c.head_dim != 64)
    return Status::Error(
        strformat("arch: aggregator head_dim %d (embed_dim %d / num_heads %d); the 3D RoPE "
                  "split [20,22,22] needs 64",
                  c.head_dim, c.dim, c.heads));
  if (c.dino_dim != c.dim)
    return Status::Error(
        strformat("arch: DINO width %d differs from the aggregator's %d", c.dino_dim, c.dim));
  if (c.cam_dim != 2 * c.dim)
    return Status::Error(
        strformat("arch: camera head dim %d, expected 2 * embed_dim = %d", c.cam_dim, 2 * c.dim));
  if (c.cam_dim % c.cam_heads != 0)
    return Status::Error(
        strformat("arch: camera head dim %d not divisible by %d heads", c.cam_dim, c.cam_heads));

  // The reduced modes: bf16 for the patch embedding and the depth head's convolutions, and bf16 or q8 for the
  // linear layers of DINO and the aggregator.
  const WType low_type = precision_ == Precision::fp32 ? WType::f32 : WType::bf16;
  const WType agg_type = precision_ == Precision::q8 ? WType::q8 : low_type;
  Loader ld(file_, &packed_bytes_);
  const int C = c.dim, p = c.patch, R = c.registers;

  // DINOv2.
  const std::string d = "aggregator.patch_embed.";
  SURE_RETURN_IF_ERROR(ld.linear(d + "patch_embed.proj", {C, 3, p, p}, low_type, &dino_.patch_embed));
  SURE_RETURN_IF_ERROR(ld.vec(d + "cls_token", {1, 1, C}, &dino_.cls));
  SURE_RETURN_IF_ERROR(ld.vec(d + "pos_embed", {1, 1 + c.pos_grid * c.pos_grid, C}, &dino_.pos_embed));
  SURE_RETURN_IF_ERROR(ld.vec(d + "register_tokens", {1, c.dino_registers, C}, &dino_.registers));
  dino_.blocks.resize(c.dino_depth);
  for (int i = 0; i < c.dino_depth; ++i)
    SURE_RETURN_IF_ERROR(ld.block(d + "blocks." + std::to_string(i), C, c.dino_heads, c.dino_hidden, false,
                                  1e-6f, agg_type, &dino_.blocks[i]));
  SURE_RETURN_IF_ERROR(ld.norm(d + "norm", C, 1e-6f, &dino_.norm));

  // Aggregator.
  SURE_RETURN_IF_ERROR(ld.vec("aggregator.camera_token", {1, 2, 1, C}, &agg_.camera_token));
  SURE_RETURN_IF_ERROR(ld.vec("aggregator.register_token", {1, 2, R, C}, &agg_.register_token));
  SURE_RETURN_IF_ERROR(ld.vec("aggregator.scale_token", {1, 2, 1, C}, &agg_.scale_token));
  agg_.frame_blocks.resize(c.depth);
  agg_.global_blocks.resize(c.depth);
  for (int i = 0; i < c.depth; ++i) {
    const std::string si = std::to_string(i);
    SURE_RETURN_IF_ERROR(ld.block("aggregator.frame_blocks." + si, C, c.heads, c.hidden, true, 1e-5f,
                                  agg_type, &agg_.frame_blocks[i]));
    SURE_RETURN_IF_ERROR(ld.block("aggregator.global_blocks." + si, C, c.heads, c.hidden, true, 1e-5f,
                                  agg_type, &agg_.global_blocks[i]));
  }

  // Camera head: fp32 always (the AdaLN loop amplifies rounding, spec §3.1).
  const int D = c.cam_dim;
  const std::string h = "camera_head.";
  SURE_RETURN_IF_ERROR(ld.vec(h + "empty_pose_tokens", {1, 1, 9}, &cam_.empty_pose));
  SURE_RETURN_IF_ERROR(ld.linear(h + "embed_pose", {D, 9}, WType::f32, &cam_.embed_pose));
  SURE_RETURN_IF_ERROR(ld.linear(h + "poseLN_modulation.1", {3 * D, D}, WType::f32, &cam_.modulation));
  SURE_RETURN_IF_ERROR(ld.norm(h + "token_norm", D, 1e-5f, &cam_.token_norm));
  SURE_RETURN_IF_ERROR(ld.norm(h + "trunk_norm", D, 1e-5f, &cam_.trunk_norm));
  cam_.adaln_norm.eps = 1e-6f;  // elementwise_affine=False
  cam_.trunk.resize(c.cam_depth);
  for (int i = 0; i < c.cam_depth; ++i)
    SURE_RETURN_IF_ERROR(ld.block(h + "trunk." + std::to_string(i), D, c.cam_heads, c.cam_hidden, false,
                                  1e-5f, WType::f32, &cam_.trunk[i]));
  SURE_RETURN_IF_ERROR(ld.linear(h + "pose_branch.fc1", {D / 2, D}, WType::f32, &cam_.pose_fc1));
  SURE_RETURN_IF_ERROR(ld.linear(h + "pose_branch.fc2", {9, D / 2}, WType::f32, &cam_.pose_fc2));

  // Heads.
  // bf16 mode: the depth head's convolutions in bf16 too (the official deployment runs the heads' weights in
  // fp32 but under bf16 autocast, which computes convolutions in bf16); the camera head stays fp32.
  SURE_RETURN_IF_ERROR(DptHead::load(file_, "depth_head.", a, &dpt_, DptMode::depth, low_type));
  packed_bytes_ += dpt_.weight_bytes();
  if (FlowSigmaHead::present(file_)) {
    SURE_RETURN_IF_ERROR(FlowSigmaHead::load(file_, "sigma_head.", a, &sigma_));
    packed_bytes_ += sigma_.weight_bytes();
  }
  return Status::Ok();
}

}  // namespace sure
