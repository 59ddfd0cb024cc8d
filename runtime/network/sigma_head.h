// SURE-Map's per-pixel matching-uncertainty head, FlowSigmaHead (training/heads/flow_sigma_head.py).
// Spec: ../shared/docs/sigma-head.md §1.
//
// forward(frame t, frame t−1), one frame pair:
//   q  = A3(t)[6:],  kv = A3(t−1)[6:]                       patch tokens of the last collected layer, [Np, D]
//   fused = q + γ ⊙ out_proj(MHA(LN_q(q), LN_kv(kv)))        torch nn.MultiheadAttention: in_proj [3D, D] =
//   [Wq;Wk;Wv]
//                                                           + bias, heads of D/num_heads, softmax(QKᵀ/√d)
//                                                           over kv
//   A3'(t) = [A3(t)[:6], fused]                              specials kept
//   feat = DPT_feature_only(A0(t), A1(t), A2(t), A3'(t))     [H, W, F]
//   raw  = conv1×1(relu(conv3×3(feat)))                      [2, H, W]
//   log σ² = −2 + softplus(raw)                              torch softplus: β = 1, x > 20 -> x
//
// Weights under "sigma_head." (cross_attn.*, dpt.*, decoder.*), present only in files converted with
// `surew convert … --merge`. Immutable after load; each session owns a SigmaWorkspace.
#pragma once

#include <cstdint>
#include <memory>
#include <string_view>

#include "runtime/format/status.h"
#include "runtime/network/dpt_head.h"

namespace sure {

class TensorLoader;
class WeightsFile;
struct Arch;

struct SigmaHeadConfig {
  int dim = 2048;  // D = 2 · aggregator embed
  int num_heads = 8;
  int patch_start = 6;
  int decoder_hidden = 32;
  float log_sigma_min = -2.0f;
  float ln_eps = 1e-5f;
};

class FlowSigmaHead;

class SigmaWorkspace {
 public:
  SigmaWorkspace();
  ~SigmaWorkspace();
  SigmaWorkspace(SigmaWorkspace&&) noexcept;
  SigmaWorkspace& operator=(SigmaWorkspace&&) noexcept;
  int64_t bytes() const;
  // Intermediates of the last forward (for tests): fused patch tokens [Np, D]; DPT features [H, W, F].
  const float* fused_patch_tokens() const;
  const float* dpt_features() const;

 private:
  friend class FlowSigmaHead;
  struct Buffers;
  std::unique_ptr<Buffers> b_;
};

class FlowSigmaHead {
 public:
  FlowSigmaHead();
  ~FlowSigmaHead();
  FlowSigmaHead(FlowSigmaHead&&) noexcept;
  FlowSigmaHead& operator=(FlowSigmaHead&&) noexcept;

  // True if the file holds any tensor under `prefix` (the head is optional).
  static bool present(const WeightsFile& wf, std::string_view prefix = "sigma_head.");
  // arch.sigma_head.num_heads gives the head count; the rest follows from the shapes of arch's tensor table
  // (errors name the tensor).
  static Status load(const WeightsFile& wf, std::string_view prefix, const Arch& arch, FlowSigmaHead* out);
  // The same through a loader (the model's, or one over a test's tensor source).
  static Status load(TensorLoader& ld, std::string_view prefix, const Arch& arch, FlowSigmaHead* out);

  const SigmaHeadConfig& config() const;
  const DptConfig& dpt_config() const;
  bool loaded() const { return w_ != nullptr; }

  // layers_t[k]: frame t's k-th collected aggregator output [P, ld]; last_tm1: frame t−1's last collected
  // output [P, ld] (ld 0 = D). log_var: [2, H, W] planar (channel 0 = log σ_u², 1 = log σ_v²), H = 14·ph, W =
  // 14·pw.
  void forward(const float* const layers_t[4], const float* last_tm1, int ph, int pw, SigmaWorkspace& ws,
               float* log_var, int threads, int64_t ld = 0) const;

  int64_t weight_bytes() const;
  // Multiply-adds ×2 of one forward at ph×pw (projections, attention, DPT trunk, decoder).
  int64_t flops(int ph, int pw) const;

 private:
  struct Weights;
  std::unique_ptr<Weights> w_;
};

}  // namespace sure
