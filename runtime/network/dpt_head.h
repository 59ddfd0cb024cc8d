// The DPT dense head of LingBot-Map (heads/dpt_head.py, the VGGT / Depth-Anything-v2 design), and the same
// trunk in feature-only mode for SURE-Map's uncertainty head. Spec: ../shared/docs/lingbot-map-spec.md §3.2.
//
// forward() for one frame, all maps HWC (channels last):
//   for k in 0..3:  x = LayerNorm_shared(layers[k][6:])        [ph*pw, dim_in]  (eps 1e-5, one norm for all
//   4)
//                   x = projects[k](x) + 0.1·UVpos(C_k)        [ph, pw, C_k]    (1×1 conv = GEMM)
//                   x = resize_layers[k](x)                    k=0: ConvT 4×4/4, k=1: ConvT 2×2/2, k=2:
//                   identity,
//                                                              k=3: Conv 3×3/2 pad 1 -> ceil(·/2)
//                   l_k = layerK_rn(x)                         3×3 conv to F channels, no bias
//   out = refinenet4(l4) -> size(l3); refinenet3(out, l3) -> size(l2); refinenet2(out, l2) -> size(l1);
//   out = refinenet1(out, l1) -> ×2                            (every resize bilinear, align_corners=True)
//   FusionBlock(x0, x1): out = x0 [+ RCU1(x1)]; out = RCU2(out); out = resize(out); out = out_conv(out) (1×1)
//   RCU(x) = relu(x) + conv2(relu(conv1(relu(x))))             (torch's in-place ReLU: the skip adds relu(x))
//   out = output_conv1(out)                                    3×3, F -> F/2 (depth) or F -> F (feature-only)
//   out = bilinear(out, H, W) + 0.1·UVpos                      H = patch·ph, W = patch·pw
//   depth mode:   c = conv1×1(relu(conv3×3(out)))  ->  depth = exp(c0), conf = 1 + exp(c1)
//   feature-only: out is returned, [H, W, F]
//
// Weights are packed once at load; a DptHead is immutable after load and may be shared by threads. All
// activation buffers live in a DptWorkspace, sized once per resolution and reused, so each concurrently
// running session (streaming, window) owns its own workspace.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <string_view>

#include "kernels/gemm/gemm.h"
#include "runtime/format/status.h"

namespace sure {

class TensorLoader;
class WeightsFile;
struct Arch;

enum class DptMode : uint8_t {
  depth,         // LingBot-Map depth head: output_conv1 F->F/2, output_conv2, exp / 1+exp activations
  feature_only,  // SURE-Map sigma-head trunk: output_conv1 F->F, final UV pos-embed kept, no output_conv2
};

// The blueprint, derived from the tensor shapes at load (and checked against Arch in depth mode).
struct DptConfig {
  int dim_in = 2048;   // token width = 2 · aggregator embed
  int features = 256;  // F
  std::array<int, 4> out_channels{256, 512, 1024, 1024};
  int patch_size = 14;
  int patch_start = 6;   // camera, 4 registers, scale
  int head_hidden = 32;  // output_conv2 hidden width (depth mode)
  int output_dim = 2;    // depth mode: channel 0 depth, channel 1 confidence
  DptMode mode = DptMode::depth;
  int out_conv1_channels() const { return mode == DptMode::depth ? features / 2 : features; }
};

class DptHead;

// Activation buffers for one frame at one resolution (grown on the first call at a new ph×pw, then reused).
class DptWorkspace {
 public:
  DptWorkspace();
  ~DptWorkspace();
  DptWorkspace(DptWorkspace&&) noexcept;
  DptWorkspace& operator=(DptWorkspace&&) noexcept;
  void reserve(const DptHead& head, int ph, int pw);  // optional: size everything up front
  int64_t bytes() const;                              // floats held, in bytes

 private:
  friend class DptHead;
  struct Buffers;
  std::unique_ptr<Buffers> b_;
};

class DptHead {
 public:
  DptHead();
  ~DptHead();
  DptHead(DptHead&&) noexcept;
  DptHead& operator=(DptHead&&) noexcept;

  // Loads "<prefix>norm.*", "<prefix>projects.{0..3}.*", "<prefix>resize_layers.{0,1,3}.*",
  // "<prefix>scratch.*" (prefix e.g. "depth_head." or "sigma_head.dpt.") with the shapes of arch's tensor
  // table, which determine DptConfig; the tokens must be 2·arch.embed_dim wide. Errors name the tensor.
  // `type` is the precision of the packed projection and convolution weights (bf16: bf16 products with
  // fp32 accumulation, like the official bf16 deployment's autocast convolutions).
  static Status load(const WeightsFile& wf, std::string_view prefix, const Arch& arch, DptHead* out,
                     DptMode mode = DptMode::depth, kernels::WType type = kernels::WType::f32);
  // The same through a loader (the model's, or one over a test's tensor source).
  static Status load(TensorLoader& ld, std::string_view prefix, const Arch& arch, DptHead* out,
                     DptMode mode = DptMode::depth, kernels::WType type = kernels::WType::f32);

  const DptConfig& config() const;
  bool loaded() const { return w_ != nullptr; }

  // layers[k] points to token 0 of one frame's k-th collected aggregator output, [P, ld] with P = patch_start
  // + ph*pw (patch tokens row-major over the ph×pw grid), ld = row stride in floats (0 means dim_in). depth,
  // conf: [H, W] with H = patch_size·ph, W = patch_size·pw. Depth mode only.
  void forward(const float* const layers[4], int ph, int pw, DptWorkspace& ws, float* depth, float* conf,
               int threads, int64_t ld = 0) const;
  // Convenience: uses a temporary workspace (allocates; use the overload above on hot paths).
  void forward(const float* const layers[4], int ph, int pw, float* depth, float* conf, int threads,
               int64_t ld = 0) const;

  // Feature-only mode: returns features [H, W, F] HWC (the PyTorch [F, H, W] map transposed), owned by ws and
  // valid until the next call with ws.
  const float* forward_features(const float* const layers[4], int ph, int pw, DptWorkspace& ws, int threads,
                                int64_t ld = 0) const;

  int64_t weight_bytes() const;  // packed weights held
  // Multiply-adds ×2 of one forward at ph×pw (convolutions, projections and the output head; norms, resizes
  // and elementwise work excluded), for the speed report.
  int64_t flops(int ph, int pw) const;

 private:
  friend class DptWorkspace;
  struct Weights;
  const float* trunk(const float* const layers[4], int ph, int pw, DptWorkspace& ws, int threads,
                     int64_t ld) const;
  void upsample(const float* out1, int ph, int pw, DptWorkspace& ws, int y0, int y1, int threads) const;
  std::unique_ptr<Weights> w_;
};

}  // namespace sure
