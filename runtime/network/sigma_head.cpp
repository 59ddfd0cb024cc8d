#include "runtime/network/sigma_head.h"

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "kernels/attention/attention.h"
#include "kernels/conv/conv.h"
#include "kernels/gemm/gemm.h"
#include "kernels/norm/norm.h"
#include "runtime/format/arch.h"
#include "runtime/format/weights_file.h"
#include "runtime/network/tensor_loader.h"

namespace sure {

using kernels::Act;
using kernels::PackedMatrix;
using kernels::WType;

namespace {

// torch.nn.functional.softplus(x) with beta 1, threshold 20, in fp32.
inline float softplus_torch(float x) {
  return x > 20.0f ? x : std::log1p(std::exp(x));
}

}  // namespace

struct FlowSigmaHead::Weights {
  SigmaHeadConfig cfg;
  // CrossAttnBlock
  std::vector<float> norm_q_w, norm_q_b, norm_kv_w, norm_kv_b;  // [D]
  PackedMatrix wq;                                              // in_proj rows [0, D): [D, D]
  PackedMatrix wkv;                                             // in_proj rows [D, 3D): [2D, D] -> K | V
  std::vector<float> bq, bkv;                                   // [D], [2D]
  PackedMatrix wo;                                              // out_proj [D, D]
  std::vector<float> bo, gamma;                                 // [D]
  // DPT trunk (feature-only) and decoder
  DptHead dpt;
  kernels::Conv2d dec0;  // 3×3 F -> 32, bias, ReLU
  kernels::Conv2d dec2;  // 1×1 32 -> 2, bias
  int64_t bytes = 0;
};

struct SigmaWorkspace::Buffers {
  int np = -1, H = -1, W = -1;
  int64_t ld = -1;
  std::vector<float> qn, kvn;  // [Np, D] layer-normed queries / keys-values source
  std::vector<float> q;        // [Np, D] projected queries
  std::vector<float> kv;       // [Np, 2D] K | V
  std::vector<float> attn;     // [Np, D] attention output (heads concatenated)
  std::vector<float> tokens3;  // [P, ld] A3'(t): specials copied, patches = fused
  std::vector<float> hidden;   // [H, W, 32]
  std::vector<float> raw;      // [H, W, 2]
  DptWorkspace dpt;
  const float* features = nullptr;
  int patch_start = 0, dim = 0;
  int64_t bytes() const {
    return int64_t(qn.size() + kvn.size() + q.size() + kv.size() + attn.size() + tokens3.size() +
                   hidden.size() + raw.size()) *
               int64_t(sizeof(float)) +
           dpt.bytes();
  }
};

SigmaWorkspace::SigmaWorkspace() : b_(std::make_unique<Buffers>()) {}
SigmaWorkspace::~SigmaWorkspace() = default;
SigmaWorkspace::SigmaWorkspace(SigmaWorkspace&&) noexcept = default;
SigmaWorkspace& SigmaWorkspace::operator=(SigmaWorkspace&&) noexcept = default;
int64_t SigmaWorkspace::bytes() const {
  return b_ ? b_->bytes() : 0;
}
const float* SigmaWorkspace::fused_patch_tokens() const {
  return b_ && !b_->tokens3.empty() ? b_->tokens3.data() + int64_t(b_->patch_start) * b_->ld : nullptr;
}
const float* SigmaWorkspace::dpt_features() const {
  return b_ ? b_->features : nullptr;
}

FlowSigmaHead::FlowSigmaHead() = default;
FlowSigmaHead::~FlowSigmaHead() = default;
FlowSigmaHead::FlowSigmaHead(FlowSigmaHead&&) noexcept = default;
FlowSigmaHead& FlowSigmaHead::operator=(FlowSigmaHead&&) noexcept = default;

const SigmaHeadConfig& FlowSigmaHead::config() const {
  SURE_CHECK(w_);
  return w_->cfg;
}
const DptConfig& FlowSigmaHead::dpt_config() const {
  SURE_CHECK(w_);
  return w_->dpt.config();
}
int64_t FlowSigmaHead::weight_bytes() const {
  return w_ ? w_->bytes + w_->dpt.weight_bytes() : 0;
}

int64_t FlowSigmaHead::flops(int ph, int pw) const {
  SURE_CHECK(w_);
  const int64_t ps = w_->dpt.config().patch_size;
  const int64_t D = w_->cfg.dim, np = int64_t(ph) * pw, hw = ps * ps * np;
  const int64_t F = w_->dpt.config().features, hid = w_->cfg.decoder_hidden;
  const int64_t attn = 2 * (np * D * 3 * D + np * np * D * 2 + np * D * D);  // in_proj, QKᵀ and PV, out_proj
  return attn + w_->dpt.flops(ph, pw) + 2 * hw * (9 * F * hid + hid * 2);
}

bool FlowSigmaHead::present(const WeightsFile& wf, std::string_view prefix) {
  for (const TensorView& t : wf.tensors())
    if (std::string_view(t.name).substr(0, prefix.size()) == prefix) return true;
  return false;
}

Status FlowSigmaHead::load(const WeightsFile& wf, std::string_view prefix, const Arch& arch,
                           FlowSigmaHead* out) {
  TensorLoader ld(tensor_source(wf), arch);
  return load(ld, prefix, arch, out);
}

Status FlowSigmaHead::load(TensorLoader& ld, std::string_view prefix, const Arch& arch, FlowSigmaHead* out) {
  auto w = std::make_unique<Weights>();
  SigmaHeadConfig& c = w->cfg;
  const std::string p(prefix);
  const std::string ca = p + "cross_attn.";
  std::vector<float> a;
  std::vector<int64_t> shape;
  SURE_RETURN_IF_ERROR(ld.vec(ca + "gamma", &w->gamma, &shape));
  c.dim = int(shape[0]);
  const int D = c.dim;
  if (D != 2 * arch.embed_dim)
    return Status::Error(strformat("weights: '%sgamma' has %d channels, expected 2·embed_dim = %d",
                                   ca.c_str(), D, 2 * arch.embed_dim));
  c.num_heads = arch.sigma_head.num_heads;
  if (c.num_heads <= 0 || D % c.num_heads != 0)
    return Status::Error(strformat("sigma head: %d heads do not divide the width %d", c.num_heads, D));
  c.patch_start = 6;
  SURE_RETURN_IF_ERROR(ld.vec(ca + "norm_q.weight", &w->norm_q_w));
  SURE_RETURN_IF_ERROR(ld.vec(ca + "norm_q.bias", &w->norm_q_b));
  SURE_RETURN_IF_ERROR(ld.vec(ca + "norm_kv.weight", &w->norm_kv_w));
  SURE_RETURN_IF_ERROR(ld.vec(ca + "norm_kv.bias", &w->norm_kv_b));
  std::vector<float> bias;
  SURE_RETURN_IF_ERROR(ld.vec(ca + "cross_attn.in_proj_weight", &a));
  SURE_RETURN_IF_ERROR(ld.vec(ca + "cross_attn.in_proj_bias", &bias));
  w->wq = PackedMatrix::pack(a.data(), D, D, D, WType::f32);
  w->wkv = PackedMatrix::pack(a.data() + int64_t(D) * D, D, 2 * D, D, WType::f32);
  w->bq.assign(bias.begin(), bias.begin() + D);
  w->bkv.assign(bias.begin() + D, bias.end());
  SURE_RETURN_IF_ERROR(ld.vec(ca + "cross_attn.out_proj.weight", &a));
  SURE_RETURN_IF_ERROR(ld.vec(ca + "cross_attn.out_proj.bias", &w->bo));
  w->wo = PackedMatrix::pack(a.data(), D, D, D, WType::f32);
  w->bytes = w->wq.bytes() + w->wkv.bytes() + w->wo.bytes() + int64_t(10 * D) * int64_t(sizeof(float));

  SURE_RETURN_IF_ERROR(DptHead::load(ld, p + "dpt.", arch, &w->dpt, DptMode::feature_only));
  SURE_RETURN_IF_ERROR(ld.conv(p + "decoder.0", 1, 1, WType::f32, &w->dec0));
  c.decoder_hidden = w->dec0.cout;
  SURE_RETURN_IF_ERROR(ld.conv(p + "decoder.2", 1, 0, WType::f32, &w->dec2));
  w->bytes += w->dec0.w.bytes() + w->dec2.w.bytes();
  out->w_ = std::move(w);
  return Status::Ok();
}

void FlowSigmaHead::forward(const float* const layers_t[4], const float* last_tm1, int ph, int pw,
                            SigmaWorkspace& ws, float* log_var, int threads, int64_t ld) const {
  SURE_CHECK(w_);
  const Weights& W = *w_;
  const SigmaHeadConfig& c = W.cfg;
  const int D = c.dim, ps = c.patch_start;
  const int np = ph * pw, P = ps + np;
  const int H = W.dpt.config().patch_size * ph, Wd = W.dpt.config().patch_size * pw;
  if (ld == 0) ld = D;
  if (!ws.b_) ws.b_ = std::make_unique<SigmaWorkspace::Buffers>();
  SigmaWorkspace::Buffers& b = *ws.b_;
  if (b.np != np || b.ld != ld || b.H != H || b.W != Wd || b.dim != D) {  // sized once per resolution
    b.qn.assign(size_t(np) * D, 0.0f);
    b.kvn.assign(size_t(np) * D, 0.0f);
    b.q.assign(size_t(np) * D, 0.0f);
    b.kv.assign(size_t(np) * 2 * D, 0.0f);
    b.attn.assign(size_t(np) * D, 0.0f);
    b.tokens3.assign(size_t(P) * ld, 0.0f);
    b.hidden.assign(size_t(H) * Wd * c.decoder_hidden, 0.0f);
    b.raw.assign(size_t(H) * Wd * 2, 0.0f);
    b.np = np, b.ld = ld, b.H = H, b.W = Wd;
    b.patch_start = ps, b.dim = D;
  }
  const float* q_tok = layers_t[3] + int64_t(ps) * ld;  // A3(t) patches
  const float* kv_tok = last_tm1 + int64_t(ps) * ld;    // A3(t−1) patches

  // CrossAttnBlock: fused = q + γ ⊙ out_proj(MHA(LN_q(q), LN_kv(kv))).
  kernels::layernorm(np, D, q_tok, ld, W.norm_q_w.data(), W.norm_q_b.data(), c.ln_eps, b.qn.data(), D,
                     threads);
  kernels::layernorm(np, D, kv_tok, ld, W.norm_kv_w.data(), W.norm_kv_b.data(), c.ln_eps, b.kvn.data(), D,
                     threads);
  kernels::Epilogue eq;
  eq.bias = W.bq.data();
  kernels::gemm(np, b.qn.data(), D, W.wq, b.q.data(), D, eq, threads);
  kernels::Epilogue ekv;
  ekv.bias = W.bkv.data();
  kernels::gemm(np, b.kvn.data(), D, W.wkv, b.kv.data(), 2 * D, ekv, threads);
  // torch 1.13 _scaled_dot_product_attention: q / √hd, softmax(q·Kᵀ)·V per head. The fused kernel (head_dim
  // 256 at full size has a fast path) with Q pre-divided as torch does, so the scale is 1.
  const int hd = D / c.num_heads;
  const float qdiv = float(std::sqrt(double(hd)));
  for (size_t i = 0; i < b.q.size(); ++i) b.q[i] = b.q[i] / qdiv;
  const kernels::KvSegment seg{b.kv.data(), b.kv.data() + D, np, 2 * int64_t(D)};
  kernels::AttentionArgs att;
  att.q = b.q.data();
  att.q_ld = D;
  att.nq = np;
  att.heads = c.num_heads;
  att.head_dim = hd;
  att.segments = &seg;
  att.nseg = 1;
  att.scale = 1.0f;
  att.out = b.attn.data();
  att.out_ld = D;
  kernels::attention(att, threads);
  // A3'(t): specials as they are, patch rows = q + γ ⊙ (attn·Woᵀ + bo).
  for (int t = 0; t < ps; ++t)
    std::copy(layers_t[3] + t * ld, layers_t[3] + t * ld + D, b.tokens3.data() + t * ld);
  kernels::Epilogue eo;
  eo.bias = W.bo.data();
  eo.gamma = W.gamma.data();
  eo.residual = q_tok;
  eo.ldr = ld;
  kernels::gemm(np, b.attn.data(), D, W.wo, b.tokens3.data() + int64_t(ps) * ld, ld, eo, threads);

  // DPT trunk (feature-only) on [A0, A1, A2, A3'], then the decoder and the softplus floor.
  const float* layers[4] = {layers_t[0], layers_t[1], layers_t[2], b.tokens3.data()};
  b.features = W.dpt.forward_features(layers, ph, pw, b.dpt, threads, ld);
  kernels::conv2d(W.dec0, b.features, H, Wd, b.hidden.data(), Act::relu, threads);
  kernels::conv2d(W.dec2, b.hidden.data(), H, Wd, b.raw.data(), Act::none, threads);
  const int64_t n = int64_t(H) * Wd;
  for (int64_t i = 0; i < n; ++i) {
    log_var[i] = c.log_sigma_min + softplus_torch(b.raw[2 * i]);
    log_var[n + i] = c.log_sigma_min + softplus_torch(b.raw[2 * i + 1]);
  }
}

}  // namespace sure
