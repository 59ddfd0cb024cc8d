#include "runtime/network/dpt_head.h"

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "kernels/conv/conv.h"
#include "kernels/gemm/gemm.h"
#include "kernels/norm/norm.h"
#include "kernels/parallel.h"
#include "kernels/resample/resample.h"
#include "runtime/format/arch.h"
#include "runtime/format/weights_file.h"
#include "runtime/network/tensor_loader.h"

namespace sure {

using kernels::Act;
using kernels::Conv2d;
using kernels::ConvTranspose2d;
using kernels::PackedMatrix;
using kernels::WType;

namespace {

constexpr float kNormEps = 1e-5f;   // DPTHead.norm: nn.LayerNorm default
constexpr float kPosRatio = 0.1f;   // _apply_pos_embed(ratio=0.1)
constexpr double kPosOmega0 = 100;  // position_grid_to_embed(omega_0=100)
constexpr int kBandRows = 32;       // the fusions' resizes and depth mode's full-resolution stages, per band

// torch.linspace(start, end, n) in fp32 on the CPU: step in fp32, the first half counted from start, the
// second half from end (so both endpoints are exact).
void linspace_f32(double start_d, double end_d, int n, float* out) {
  const float start = float(start_d), end = float(end_d);
  if (n == 1) {
    out[0] = start;
    return;
  }
  const float step = (end - start) / float(n - 1);
  const int halfway = n / 2;
  for (int i = 0; i < n; ++i) out[i] = i < halfway ? start + step * float(i) : end - step * float(n - i - 1);
}

// 0.1·UVpos(C) on an h×w map for an image of aspect W/H (heads/utils.py: create_uv_grid,
// position_grid_to_embed): channel c of pixel (y, x) is [sin(xω) | cos(xω) | sin(yω) | cos(yω)], C/4 each,
// ω_m = 100^(−m/(C/4)). Grid in fp32 (linspace), sin/cos in double, cast to fp32, times 0.1f (as the fp32
// tensor ops do). Separable: px [w, C/2] holds the x half of each pixel, py [h, C/2] the y half.
void uv_pos_tables(int h, int w, int channels, double aspect, std::vector<float>* px,
                   std::vector<float>* py) {
  const double diag = std::sqrt(aspect * aspect + 1.0);
  const double span_x = aspect / diag, span_y = 1.0 / diag;
  std::vector<float> xs(w), ys(h);
  linspace_f32(-span_x * (w - 1) / w, span_x * (w - 1) / w, w, xs.data());
  linspace_f32(-span_y * (h - 1) / h, span_y * (h - 1) / h, h, ys.data());
  const int q = channels / 4;
  std::vector<double> omega(q);
  for (int m = 0; m < q; ++m) omega[m] = 1.0 / std::pow(kPosOmega0, double(m) / double(q));
  auto fill = [&](const std::vector<float>& pos, std::vector<float>* t) {
    t->resize(pos.size() * 2 * q);
    for (size_t i = 0; i < pos.size(); ++i) {
      for (int m = 0; m < q; ++m) {
        const double a = double(pos[i]) * omega[m];
        (*t)[i * 2 * q + m] = float(std::sin(a)) * kPosRatio;
        (*t)[i * 2 * q + q + m] = float(std::cos(a)) * kPosRatio;
      }
    }
  };
  fill(xs, px);
  fill(ys, py);
}

// x [rows, w, C] (the map's rows y0..y0 + rows - 1) += 0.1·UVpos from the separable tables, rows in parallel.
void add_uv_pos(float* x, int y0, int rows, int w, int channels, const std::vector<float>& px,
                const std::vector<float>& py, int threads) {
  const int half = channels / 2;
  kernels::parallel_for(rows, threads, [&](int64_t y) {
    const float* ry = py.data() + (y0 + y) * half;
    for (int xx = 0; xx < w; ++xx) {
      float* p = x + (y * w + xx) * channels;
      const float* rx = px.data() + int64_t(xx) * half;
      for (int c = 0; c < half; ++c) p[c] = p[c] + rx[c];
      for (int c = 0; c < half; ++c) p[half + c] = p[half + c] + ry[c];
    }
  });
}

void relu_inplace(float* x, int64_t n) {
  for (int64_t i = 0; i < n; ++i) x[i] = x[i] > 0.0f ? x[i] : 0.0f;
}

void add_inplace(float* x, const float* y, int64_t n) {  // x = x + y
  for (int64_t i = 0; i < n; ++i) x[i] = x[i] + y[i];
}

void add_inplace_threaded(float* x, const float* y, int64_t n, int threads) {
  constexpr int64_t kChunk = int64_t{1} << 16;
  const int64_t chunks = (n + kChunk - 1) / kChunk;
  kernels::parallel_for(chunks, threads, [&](int64_t c) {
    const int64_t b = c * kChunk, e = std::min(n, b + kChunk);
    add_inplace(x + b, y + b, e - b);
  });
}

}  // namespace

struct DptHead::Weights {
  DptConfig cfg;
  std::vector<float> norm_w, norm_b;         // [dim_in]
  std::array<PackedMatrix, 4> proj_w;        // [C_k, dim_in] (1×1 conv as GEMM)
  std::array<std::vector<float>, 4> proj_b;  // [C_k]
  ConvTranspose2d resize0, resize1;          // 4×4/4 on C_0, 2×2/2 on C_1
  Conv2d resize3;                            // 3×3/2 pad 1 on C_3
  std::array<Conv2d, 4> layer_rn;            // 3×3 C_k -> F, no bias
  struct Rcu {
    Conv2d conv1, conv2;  // 3×3 F -> F, bias
  };
  struct Fusion {
    bool has_rcu1 = true;
    Rcu rcu1, rcu2;
    Conv2d out_conv;  // 1×1 F -> F, bias
  };
  std::array<Fusion, 4> refine;   // refinenet1..4 at 0..3
  Conv2d out_conv1;               // 3×3 F -> F/2 (depth) or F (feature-only)
  Conv2d out_conv2a, out_conv2b;  // 3×3 F/2 -> 32 + ReLU, 1×1 32 -> 2 (depth mode)
  int64_t bytes = 0;
};

// Spatial sizes of one resolution (ph×pw patches).
struct DptSizes {
  int ph, pw, H, W;
  std::array<int, 4> h, w;  // l1..l4 maps
  int fh, fw;               // refinenet1 output (2·l1)
  DptSizes(const DptConfig& c, int ph_, int pw_) : ph(ph_), pw(pw_) {
    H = c.patch_size * ph;
    W = c.patch_size * pw;
    h = {4 * ph, 2 * ph, ph, kernels::conv2d_out_size(ph, 3, 2, 1)};
    w = {4 * pw, 2 * pw, pw, kernels::conv2d_out_size(pw, 3, 2, 1)};
    fh = 2 * h[0];
    fw = 2 * w[0];
  }
};

// The activations of one frame. The maps live in one arena, laid out by liveness (DptArena): the per-layer
// norm / projection / resize outputs are dead before the fusion starts, the fusion's scratch and outputs and
// then the output maps reuse it, so the workspace holds about the largest stage, not the sum of all; the
// fusions' resizes and depth mode's full-resolution stages run in bands of kBandRows output rows, so no
// full-resolution map is held whole (the workspace's size at full size: docs/precision.md). Only the l_k maps (alive from their layer to their fusion) and
// the position tables have buffers of their own.
struct DptWorkspace::Buffers {
  int ph = -1, pw = -1;
  const DptHead::Weights* w = nullptr;
  std::vector<float> arena;                  // see DptArena
  float *norm = nullptr, *proj = nullptr;    // [ph·pw, dim_in]; [ph, pw, C_k] (+pos), one k at a time
  float* resized = nullptr;                  // after resize_layers[k] (k = 0, 1, 3), one k at a time
  float* band = nullptr;                     // a band of a fusion's resize output, [kBandRows, ow, F]
  float* big1 = nullptr;                     // fusion outputs up to [fh, fw, F]
  float *t0 = nullptr, *t1 = nullptr;        // fusion scratch up to the largest fusion input (l1)
  float* out1 = nullptr;                     // output_conv1's output [fh, fw, C1]
  float *full = nullptr, *hidden = nullptr;  // [H, W, C1] (feature-only) or a band of it; a band of hidden
  float* out2 = nullptr;                     // a band of [H, W, output_dim]
  std::array<std::vector<float>, 4> rn;      // l_k [h_k, w_k, F]
  // 0.1·UVpos(C_k) at [ph, pw] and 0.1·UVpos(C1) at [H, W], separable: [w, C/2] and [h, C/2].
  std::array<std::vector<float>, 4> pos_x, pos_y;
  std::vector<float> pos_out_x, pos_out_y;
  int64_t bytes() const {
    int64_t n = int64_t(arena.size() + pos_out_x.size() + pos_out_y.size());
    for (int k = 0; k < 4; ++k) n += int64_t(rn[k].size() + pos_x[k].size() + pos_y[k].size());
    return n * int64_t(sizeof(float));
  }
};

namespace {
// Offsets (floats, 64-byte aligned) of the maps in the arena; the maps a step reads and writes are disjoint:
//   layers (k = 0..3)   norm | proj | resized
//   fusion              t0 (the RCUs' scratch) or band | t1 (the RCUs' output, read by the banded resize) |
//                       big1 (out_conv's output, the next fusion's x0, h·w·F ≤ l1), not before out1's end
//   output              out1 (output_conv1's output) at 0; then full, hidden, out2 (over big1, dead by then):
//                       depth mode's bands of kBandRows rows (+ 1 each side), or the whole [H, W, C1] map in
//                       feature-only mode.
struct DptArena {
  int64_t norm = 0, proj = 0, resized = 0, band = 0, t0 = 0, t1 = 0, big1 = 0, out1 = 0, full = 0, hidden = 0,
          out2 = 0, size = 0;
  DptArena(const DptConfig& c, const DptSizes& s) {
    auto up = [](int64_t n) { return (n + 15) / 16 * 16; };
    const int64_t np = int64_t(s.ph) * s.pw, F = c.features, C1 = c.out_conv1_channels();
    int64_t proj_n = 0, resized_n = 0;
    for (int k = 0; k < 4; ++k) {
      proj_n = std::max(proj_n, np * c.out_channels[k]);
      if (k != 2) resized_n = std::max(resized_n, int64_t(s.h[k]) * s.w[k] * c.out_channels[k]);
    }
    proj = up(np * c.dim_in);
    resized = proj + up(proj_n);
    const int64_t layers_end = resized + resized_n;
    const int64_t big = int64_t(s.fh) * s.fw * F, out1_n = int64_t(s.fh) * s.fw * C1;
    const int64_t lvl = int64_t(s.h[0]) * s.w[0] * F;  // the largest fusion input (l1)
    t1 = up(std::max(lvl, int64_t(kBandRows) * s.fw * F));
    big1 = std::max(t1 + up(lvl), up(out1_n));
    const int64_t fusion_end = big1 + std::max(big, lvl);
    full = up(out1_n);
    const bool depth = c.mode == DptMode::depth;
    const int64_t rows = depth ? std::min(s.H, kBandRows + 2) : s.H;
    hidden = full + up(rows * s.W * C1);
    out2 = hidden + up(depth ? rows * s.W * c.head_hidden : 0);
    const int64_t out2_n = depth ? int64_t(kBandRows) * s.W * c.output_dim : 0;
    size = std::max({layers_end, fusion_end, out2 + out2_n});
  }
};
}  // namespace

DptWorkspace::DptWorkspace() : b_(std::make_unique<Buffers>()) {}
DptWorkspace::~DptWorkspace() = default;
DptWorkspace::DptWorkspace(DptWorkspace&&) noexcept = default;
DptWorkspace& DptWorkspace::operator=(DptWorkspace&&) noexcept = default;
int64_t DptWorkspace::bytes() const {
  return b_ ? b_->bytes() : 0;
}

void DptWorkspace::reserve(const DptHead& head, int ph, int pw) {
  SURE_CHECK(head.loaded() && ph > 0 && pw > 0);
  if (!b_) b_ = std::make_unique<Buffers>();
  Buffers& b = *b_;
  const DptHead::Weights& W = *head.w_;
  if (b.w == &W && b.ph == ph && b.pw == pw) return;
  const DptConfig& c = W.cfg;
  const DptSizes s(c, ph, pw);
  const double aspect = double(s.W) / double(s.H);
  const int F = c.features, C1 = c.out_conv1_channels();
  const DptArena ar(c, s);
  b.arena.assign(size_t(ar.size), 0.0f);
  float* base = b.arena.data();
  b.norm = base + ar.norm;
  b.proj = base + ar.proj;
  b.resized = base + ar.resized;
  b.band = base + ar.band;
  b.big1 = base + ar.big1;
  b.t0 = base + ar.t0;
  b.t1 = base + ar.t1;
  b.out1 = base + ar.out1;
  b.full = base + ar.full;
  b.hidden = base + ar.hidden;
  b.out2 = base + ar.out2;
  for (int k = 0; k < 4; ++k) {
    b.rn[k].assign(size_t(s.h[k]) * s.w[k] * F, 0.0f);
    uv_pos_tables(ph, pw, c.out_channels[k], aspect, &b.pos_x[k], &b.pos_y[k]);
  }
  uv_pos_tables(s.H, s.W, C1, aspect, &b.pos_out_x, &b.pos_out_y);
  b.w = &W;
  b.ph = ph;
  b.pw = pw;
}

DptHead::DptHead() = default;
DptHead::~DptHead() = default;
DptHead::DptHead(DptHead&&) noexcept = default;
DptHead& DptHead::operator=(DptHead&&) noexcept = default;

const DptConfig& DptHead::config() const {
  SURE_CHECK(w_);
  return w_->cfg;
}

int64_t DptHead::weight_bytes() const {
  return w_ ? w_->bytes : 0;
}

int64_t DptHead::flops(int ph, int pw) const {
  SURE_CHECK(w_);
  const DptConfig& c = w_->cfg;
  const DptSizes s(c, ph, pw);
  const int64_t F = c.features, np = int64_t(ph) * pw, C1 = c.out_conv1_channels();
  auto px = [&](int k) { return int64_t(s.h[k]) * s.w[k]; };
  int64_t f = 0;
  for (int k = 0; k < 4; ++k) {
    const int64_t ck = c.out_channels[k];
    f += np * c.dim_in * ck;                    // projects
    if (k == 0) f += np * ck * 16 * ck;         // ConvT 4×4/4
    if (k == 1) f += np * ck * 4 * ck;          // ConvT 2×2/2
    if (k == 3) f += px(3) * 9 * ck * ck;       // Conv 3×3/2
    f += px(k) * 9 * ck * F;                    // layerK_rn
    f += px(k) * 9 * F * F * (k == 3 ? 2 : 4);  // RCUs of refinenet(k+1)
  }
  f += (px(2) + px(1) + px(0) + int64_t(s.fh) * s.fw) * F * F;  // out_convs at their output sizes
  f += int64_t(s.fh) * s.fw * 9 * F * C1;                       // output_conv1
  if (c.mode == DptMode::depth)
    f += int64_t(s.H) * s.W * (9 * C1 * c.head_hidden + int64_t(c.head_hidden) * c.output_dim);
  return 2 * f;
}

Status DptHead::load(const WeightsFile& wf, std::string_view prefix, const Arch& arch, DptHead* out,
                     DptMode mode, WType type) {
  TensorLoader ld(tensor_source(wf), arch);
  return load(ld, prefix, arch, out, mode, type);
}

Status DptHead::load(TensorLoader& ld, std::string_view prefix, const Arch& arch, DptHead* out, DptMode mode,
                     WType type) {
  auto w = std::make_unique<Weights>();
  DptConfig& c = w->cfg;
  c.mode = mode;
  c.patch_size = arch.patch_size;
  const std::string p(prefix);
  std::vector<float> a;
  std::vector<int64_t> shape;
  auto held = [&](const PackedMatrix& m, const std::vector<float>& bias) {
    w->bytes += m.bytes() + int64_t(bias.size() * sizeof(float));
  };
  auto conv = [&](const std::string& name, int stride, int pad, Conv2d* dst) -> Status {
    SURE_RETURN_IF_ERROR(ld.conv(p + name, stride, pad, type, dst));
    held(dst->w, dst->bias);
    return Status::Ok();
  };

  // Sizes: the table's shapes (in depth mode those of arch.dpt; feature-only, those of its own head).
  SURE_RETURN_IF_ERROR(ld.vec(p + "norm.weight", &w->norm_w, &shape));
  c.dim_in = int(shape[0]);
  if (c.dim_in != 2 * arch.embed_dim)
    return Status::Error(strformat("weights: '%snorm.weight' has %d channels, expected 2·embed_dim = %d",
                                   p.c_str(), c.dim_in, 2 * arch.embed_dim));
  SURE_RETURN_IF_ERROR(ld.vec(p + "norm.bias", &w->norm_b));
  for (int k = 0; k < 4; ++k) {
    const std::string n = p + "projects." + std::to_string(k);
    SURE_RETURN_IF_ERROR(ld.vec(n + ".weight", &a, &shape));
    c.out_channels[k] = int(shape[0]);
    SURE_RETURN_IF_ERROR(ld.vec(n + ".bias", &w->proj_b[k]));
    w->proj_w[k] = PackedMatrix::pack(a.data(), c.dim_in, c.out_channels[k], c.dim_in, type);
    held(w->proj_w[k], w->proj_b[k]);
  }
  const auto& oc = c.out_channels;
  SURE_RETURN_IF_ERROR(ld.conv_transpose(p + "resize_layers.0", type, &w->resize0));
  held(w->resize0.w, w->resize0.bias);
  SURE_RETURN_IF_ERROR(ld.conv_transpose(p + "resize_layers.1", type, &w->resize1));
  held(w->resize1.w, w->resize1.bias);
  SURE_RETURN_IF_ERROR(conv("resize_layers.3", 2, 1, &w->resize3));
  for (int k = 0; k < 4; ++k)
    SURE_RETURN_IF_ERROR(conv("scratch.layer" + std::to_string(k + 1) + "_rn", 1, 1, &w->layer_rn[k]));
  c.features = w->layer_rn[0].cout;
  for (int r = 0; r < 4; ++r) {
    const std::string n = "scratch.refinenet" + std::to_string(r + 1);
    Weights::Fusion& f = w->refine[r];
    f.has_rcu1 = r != 3;  // refinenet4 has no residual input
    if (f.has_rcu1) {
      SURE_RETURN_IF_ERROR(conv(n + ".resConfUnit1.conv1", 1, 1, &f.rcu1.conv1));
      SURE_RETURN_IF_ERROR(conv(n + ".resConfUnit1.conv2", 1, 1, &f.rcu1.conv2));
    }
    SURE_RETURN_IF_ERROR(conv(n + ".resConfUnit2.conv1", 1, 1, &f.rcu2.conv1));
    SURE_RETURN_IF_ERROR(conv(n + ".resConfUnit2.conv2", 1, 1, &f.rcu2.conv2));
    SURE_RETURN_IF_ERROR(conv(n + ".out_conv", 1, 0, &f.out_conv));
  }
  SURE_RETURN_IF_ERROR(conv("scratch.output_conv1", 1, 1, &w->out_conv1));
  if (w->out_conv1.cout != c.out_conv1_channels())
    return Status::Error(strformat("weights: '%sscratch.output_conv1' has %d outputs, the %s head needs %d",
                                   p.c_str(), w->out_conv1.cout, mode == DptMode::depth ? "depth" : "feature",
                                   c.out_conv1_channels()));
  if (mode == DptMode::depth) {
    SURE_RETURN_IF_ERROR(conv("scratch.output_conv2.0", 1, 1, &w->out_conv2a));
    c.head_hidden = w->out_conv2a.cout;
    SURE_RETURN_IF_ERROR(conv("scratch.output_conv2.2", 1, 0, &w->out_conv2b));
    c.output_dim = w->out_conv2b.cout;
  } else {
    c.output_dim = 0;
  }
  const int F = c.features;
  if (F % 8 != 0 || c.out_conv1_channels() % 4 != 0)
    return Status::Error(strformat("weights: '%s' DPT features %d must be a multiple of 8", p.c_str(), F));
  for (int k = 0; k < 4; ++k)
    if (oc[k] % 4 != 0)
      return Status::Error(
          strformat("weights: '%sprojects.%d' has %d channels, not a multiple of 4", p.c_str(), k, oc[k]));
  out->w_ = std::move(w);
  return Status::Ok();
}

// The trunk up to and including output_conv1; returns its [fh, fw, C1] output in the workspace.
const float* DptHead::trunk(const float* const layers[4], int ph, int pw, DptWorkspace& ws, int threads,
                            int64_t ld) const {
  SURE_CHECK(w_);
  ws.reserve(*this, ph, pw);
  DptWorkspace::Buffers& b = *ws.b_;
  const Weights& W = *w_;
  const DptConfig& c = W.cfg;
  const DptSizes s(c, ph, pw);
  const int F = c.features;
  const int np = ph * pw;
  if (ld == 0) ld = c.dim_in;

  // Per collected layer: shared LayerNorm, 1×1 projection (+bias) + 0.1·UVpos, resize layer, layerK_rn.
  for (int k = 0; k < 4; ++k) {
    const int ck = c.out_channels[k];
    kernels::layernorm(np, c.dim_in, layers[k] + int64_t(c.patch_start) * ld, ld, W.norm_w.data(),
                       W.norm_b.data(), kNormEps, b.norm, c.dim_in, threads);
    kernels::Epilogue ep;
    ep.bias = W.proj_b[k].data();
    kernels::gemm(np, b.norm, c.dim_in, W.proj_w[k], b.proj, ck, ep, threads);
    // (acc + bias) + pos, the order of `projects[k](x)` then `x + pos_embed`.
    add_uv_pos(b.proj, 0, ph, pw, ck, b.pos_x[k], b.pos_y[k], threads);
    const float* x = b.proj;
    if (k == 0) {
      kernels::conv_transpose2d(W.resize0, x, ph, pw, b.resized, Act::none, threads);
      x = b.resized;
    } else if (k == 1) {
      kernels::conv_transpose2d(W.resize1, x, ph, pw, b.resized, Act::none, threads);
      x = b.resized;
    } else if (k == 3) {
      kernels::conv2d(W.resize3, x, ph, pw, b.resized, Act::none, threads);
      x = b.resized;
    }
    kernels::conv2d(W.layer_rn[k], x, s.h[k], s.w[k], b.rn[k].data(), Act::none, threads);
  }

  // RCU with torch's in-place ReLU: x <- relu(x); out = conv2(relu(conv1(x))) + x. x is overwritten.
  auto rcu = [&](const Weights::Rcu& r, float* x, int h, int w, float* out) {
    const int64_t n = int64_t(h) * w * F;
    relu_inplace(x, n);
    kernels::conv2d(r.conv1, x, h, w, b.t0, Act::relu, threads);
    kernels::ConvParams cp;
    cp.residual = x;
    kernels::conv2d(r.conv2, b.t0, h, w, out, cp, threads);
  };
  // FeatureFusionBlock: out = x0 [+ RCU1(x1)]; RCU2; bilinear (align_corners) to oh×ow; 1×1 out_conv -> big1,
  // the last two in bands of output rows. x0 is big1 (or, for refinenet4, l4 itself); x1 = l_k is consumed.
  auto fusion = [&](const Weights::Fusion& f, float* x0, float* x1, int h, int w, int oh, int ow) {
    const int64_t n = int64_t(h) * w * F;
    if (f.has_rcu1) {
      rcu(f.rcu1, x1, h, w, b.t1);
      add_inplace_threaded(x0, b.t1, n, threads);  // x0 + res
    }
    rcu(f.rcu2, x0, h, w, b.t1);
    for (int r0 = 0; r0 < oh; r0 += kBandRows) {
      const int r1 = std::min(oh, r0 + kBandRows);
      kernels::resize_bilinear_align_corners_rows(b.t1, h, w, F, b.band, oh, ow, r0, r1, threads);
      kernels::conv2d(f.out_conv, b.band, r1 - r0, ow, b.big1 + int64_t(r0) * ow * F, Act::none, threads);
    }
  };
  fusion(W.refine[3], b.rn[3].data(), nullptr, s.h[3], s.w[3], s.h[2], s.w[2]);
  fusion(W.refine[2], b.big1, b.rn[2].data(), s.h[2], s.w[2], s.h[1], s.w[1]);
  fusion(W.refine[1], b.big1, b.rn[1].data(), s.h[1], s.w[1], s.h[0], s.w[0]);
  fusion(W.refine[0], b.big1, b.rn[0].data(), s.h[0], s.w[0], s.fh, s.fw);

  kernels::conv2d(W.out_conv1, b.big1, s.fh, s.fw, b.out1, Act::none, threads);
  return b.out1;
}

// output_conv1's map bilinear to (H, W) + 0.1·UVpos, rows y0..y1 - 1 into b.full.
void DptHead::upsample(const float* out1, int ph, int pw, DptWorkspace& ws, int y0, int y1,
                       int threads) const {
  DptWorkspace::Buffers& b = *ws.b_;
  const DptSizes s(w_->cfg, ph, pw);
  const int C1 = w_->cfg.out_conv1_channels();
  kernels::resize_bilinear_align_corners_rows(out1, s.fh, s.fw, C1, b.full, s.H, s.W, y0, y1, threads);
  add_uv_pos(b.full, y0, y1 - y0, s.W, C1, b.pos_out_x, b.pos_out_y, threads);
}

void DptHead::forward(const float* const layers[4], int ph, int pw, DptWorkspace& ws, float* depth,
                      float* conf, int threads, int64_t ld) const {
  SURE_CHECK(w_ && w_->cfg.mode == DptMode::depth);
  const float* out1 = trunk(layers, ph, pw, ws, threads, ld);
  DptWorkspace::Buffers& b = *ws.b_;
  const Weights& W = *w_;
  const int H = W.cfg.patch_size * ph, Wd = W.cfg.patch_size * pw;
  // Bands of output rows; the 3×3 conv of a band reads one row more each side (upsampled again), its outputs
  // there (computed against the band's zero padding) are dropped.
  for (int y0 = 0; y0 < H; y0 += kBandRows) {
    const int y1 = std::min(H, y0 + kBandRows), a = std::max(0, y0 - 1), e = std::min(H, y1 + 1);
    upsample(out1, ph, pw, ws, a, e, threads);
    kernels::conv2d(W.out_conv2a, b.full, e - a, Wd, b.hidden, Act::relu, threads);
    const float* hidden = b.hidden + int64_t(y0 - a) * Wd * W.cfg.head_hidden;
    kernels::conv2d(W.out_conv2b, hidden, y1 - y0, Wd, b.out2, Act::none, threads);
    // activate_head: depth = exp(c0) ("exp"), conf = 1 + exp(c1) ("expp1").
    const int64_t n = int64_t(y1 - y0) * Wd, at = int64_t(y0) * Wd;
    const float* o = b.out2;
    for (int64_t i = 0; i < n; ++i) {
      depth[at + i] = std::exp(o[2 * i]);
      conf[at + i] = 1.0f + std::exp(o[2 * i + 1]);
    }
  }
}

void DptHead::forward(const float* const layers[4], int ph, int pw, float* depth, float* conf, int threads,
                      int64_t ld) const {
  DptWorkspace ws;
  forward(layers, ph, pw, ws, depth, conf, threads, ld);
}

const float* DptHead::forward_features(const float* const layers[4], int ph, int pw, DptWorkspace& ws,
                                       int threads, int64_t ld) const {
  SURE_CHECK(w_ && w_->cfg.mode == DptMode::feature_only);
  const float* out1 = trunk(layers, ph, pw, ws, threads, ld);
  upsample(out1, ph, pw, ws, 0, w_->cfg.patch_size * ph, threads);
  return ws.b_->full;
}

}  // namespace sure
