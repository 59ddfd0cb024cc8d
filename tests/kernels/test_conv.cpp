// Convolutions (GEMM-lowered, HWC): every shape family on every ISA against the plain-loop reference, fp32
// and bf16 weights, fused bias / ReLU / residual / ReLU-on-input, 1 vs 2 threads bit-identical, and
// hand-built delta kernels that pin down the PyTorch weight layouts independently of the reference; the
// GEMM-lowered path bit for bit against the GEMM on a stored im2col.
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <random>
#include <string>
#include <vector>

#include "kernels/conv/conv.h"
#include "kernels/cpu.h"
#include "kernels/gemm/gemm_kernels.h"
#include "kernels/tuning.h"
#include "tests/kernels/isa_scope.h"
#include "tests/random_data.h"

namespace sk = sure::kernels;

namespace {

using sure::test::available_isas;
using sure::test::IsaScope;

// Named tolerances, relative to Σ|w|·|x| + |b| of each output (the natural scale of its rounding error).
constexpr double kConvF32Rel = 1e-5;   // fp32 GEMM: reordered fp32 sums over K <= 600 (observed ~1e-7)
constexpr double kConvBf16Rel = 8e-3;  // weights and activations rounded to bf16 (RNE, 2 × 2^-8) + fp32 sums

std::vector<float> abs_of(const std::vector<float>& v) {
  std::vector<float> a(v.size());
  for (size_t i = 0; i < v.size(); ++i) a[i] = std::abs(v[i]);
  return a;
}

// max over outputs of |got − ref| / (scale + tiny); scale = Σ|w||x| + |b| (+|residual|).
double worst_rel(const std::vector<float>& got, const std::vector<float>& ref,
                 const std::vector<float>& scale) {
  double worst = 0.0;
  for (size_t i = 0; i < got.size(); ++i)
    worst = std::max(worst, std::abs(static_cast<double>(got[i]) - ref[i]) / (scale[i] + 1e-30));
  return worst;
}

struct ConvCase {
  int kh, stride, pad;
  int h, w, cin, cout;
  bool bias, relu_out, relu_in, residual;
};

void run_conv_case(const ConvCase& t, sk::WType type, int threads, std::vector<float>* out_y = nullptr) {
  const int kh = t.kh, kw = t.kh;
  const int oh = sk::conv2d_out_size(t.h, kh, t.stride, t.pad),
            ow = sk::conv2d_out_size(t.w, kw, t.stride, t.pad);
  REQUIRE(oh > 0);
  REQUIRE(ow > 0);
  const auto wts =
      sure::test::uniform_floats(static_cast<size_t>(t.cout) * t.cin * kh * kw, 100u + t.cin * 7 + t.cout);
  const auto bias = sure::test::uniform_floats(t.cout, 5u + t.cout);
  const auto x = sure::test::uniform_floats(static_cast<size_t>(t.h) * t.w * t.cin, 17u + t.h * 3 + t.w);
  const auto res = sure::test::uniform_floats(static_cast<size_t>(oh) * ow * t.cout, 23u);
  const float* b = t.bias ? bias.data() : nullptr;
  sk::ConvParams p;
  p.act = t.relu_out ? sk::Act::relu : sk::Act::none;
  p.relu_input = t.relu_in;
  p.residual = t.residual ? res.data() : nullptr;

  std::vector<float> ref(static_cast<size_t>(oh) * ow * t.cout), y(ref.size(), 1e30f), scale(ref.size());
  sk::conv2d_reference(wts.data(), b, t.cout, t.cin, kh, kw, t.stride, t.pad, x.data(), t.h, t.w, ref.data(),
                       p);
  {  // error scale: Σ|w||x'| + |b| + |r|
    const auto aw = abs_of(wts), ax = abs_of(x), ab = abs_of(bias), ar = abs_of(res);
    sk::ConvParams q;
    q.residual = t.residual ? ar.data() : nullptr;
    sk::conv2d_reference(aw.data(), t.bias ? ab.data() : nullptr, t.cout, t.cin, kh, kw, t.stride, t.pad,
                         ax.data(), t.h, t.w, scale.data(), q);
  }
  const sk::Conv2d conv = sk::pack_conv2d(wts.data(), b, t.cout, t.cin, kh, kw, t.stride, t.pad, type);
  sk::conv2d(conv, x.data(), t.h, t.w, y.data(), p, threads);
  const double tol = type == sk::WType::f32 ? kConvF32Rel : kConvBf16Rel;
  CHECK(worst_rel(y, ref, scale) <= tol);
  if (out_y) *out_y = y;
}

}  // namespace

TEST_CASE("conv2d: every lowering on every ISA vs the reference (fp32 and bf16)") {
  IsaScope scope;
  std::vector<ConvCase> cases;
  const int channels[] = {1, 3, 17, 32, 33};
  for (int cin : channels)
    for (int cout : {1, 17, 33}) {
      cases.push_back({3, 1, 1, 5, 7, cin, cout, true, false, false, false});  // 3×3 s1 p1
      cases.push_back({3, 2, 1, 5, 7, cin, cout, true, true, false, false});   // 3×3 s2 p1 (odd -> ceil)
      cases.push_back({1, 1, 0, 5, 7, cin, cout, cout != 17, false, false, false});  // 1×1 (direct GEMM)
    }
  cases.push_back({3, 1, 1, 1, 1, 3, 5, true, false, false, false});  // 1×1 image, all padding
  cases.push_back({3, 2, 1, 1, 1, 17, 4, false, false, false, false});
  cases.push_back({3, 1, 1, 9, 13, 32, 32, true, true, true, true});  // RCU conv: relu(in), relu(out), +res
  cases.push_back({3, 1, 1, 11, 3, 33, 32, true, false, true, true});
  cases.push_back({1, 1, 0, 6, 5, 33, 32, true, false, true, true});  // 1×1 with relu(in) -> im2col path
  cases.push_back({1, 1, 0, 1, 1, 32, 33, true, true, false, true});
  cases.push_back({14, 14, 0, 28, 42, 3, 32, true, false, false, false});   // patch embed 2×3 patches
  cases.push_back({14, 14, 0, 14, 14, 3, 17, false, false, false, false});  // single patch
  cases.push_back({14, 14, 0, 42, 14, 1, 33, true, false, false, false});
  for (sk::Isa isa : available_isas()) {
    REQUIRE(sk::set_isa(isa));
    for (sk::WType type : {sk::WType::f32, sk::WType::bf16})
      for (const ConvCase& t : cases) {
        const std::string isa_s = sk::isa_name(isa);
        CAPTURE(isa_s);
        const std::string type_s = type == sk::WType::f32 ? "f32" : "bf16";
        CAPTURE(type_s);
        CAPTURE(t.kh);
        CAPTURE(t.stride);
        CAPTURE(t.h);
        CAPTURE(t.w);
        CAPTURE(t.cin);
        CAPTURE(t.cout);
        CAPTURE(t.relu_in);
        CAPTURE(t.residual);
        run_conv_case(t, type, 1);
      }
  }
}

TEST_CASE("conv2d: 1 vs 2 threads bit-identical (sequential bands, parallel bands, direct 1x1)") {
  IsaScope scope;
  // 64×64×64 3×3: ~7 rows per 1 MiB band -> 10 bands (parallel-band path at 2 threads);
  // 9×13 3×3: one band (threaded GEMM path); 1×1 direct.
  const ConvCase cases[] = {{3, 1, 1, 64, 64, 64, 48, true, true, true, false},
                            {3, 2, 1, 64, 64, 64, 33, true, false, false, true},
                            {3, 1, 1, 9, 13, 33, 40, true, true, false, false},
                            {1, 1, 0, 31, 17, 33, 70, true, false, false, true}};
  for (sk::Isa isa : available_isas()) {
    REQUIRE(sk::set_isa(isa));
    for (const ConvCase& t : cases) {
      const std::string isa_s = sk::isa_name(isa);
      CAPTURE(isa_s);
      CAPTURE(t.kh);
      CAPTURE(t.stride);
      CAPTURE(t.h);
      std::vector<float> y1, y2;
      run_conv_case(t, sk::WType::f32, 1, &y1);
      run_conv_case(t, sk::WType::f32, 2, &y2);
      REQUIRE(y1.size() == y2.size());
      CHECK(std::memcmp(y1.data(), y2.data(), y1.size() * sizeof(float)) == 0);
    }
  }
}

TEST_CASE("conv2d: residual may be the output buffer itself (y += conv(x))") {
  IsaScope scope;
  const int h = 9, w = 6, cin = 17, cout = 33;
  const auto wts = sure::test::uniform_floats(static_cast<size_t>(cout) * cin * 9, 41u);
  const auto bias = sure::test::uniform_floats(cout, 42u);
  const auto x = sure::test::uniform_floats(static_cast<size_t>(h) * w * cin, 43u);
  const auto r = sure::test::uniform_floats(static_cast<size_t>(h) * w * cout, 44u);
  for (sk::Isa isa : available_isas()) {
    REQUIRE(sk::set_isa(isa));
    for (int k : {1, 3}) {
      const std::string isa_s = sk::isa_name(isa);
      CAPTURE(isa_s);
      CAPTURE(k);
      const int pad = k / 2;
      const std::vector<float> wk(wts.begin(), wts.begin() + static_cast<int64_t>(cout) * cin * k * k);
      const sk::Conv2d conv =
          sk::pack_conv2d(wk.data(), bias.data(), cout, cin, k, k, 1, pad, sk::WType::f32);
      sk::ConvParams sep;
      sep.residual = r.data();
      std::vector<float> want(r.size()), y = r;
      sk::conv2d(conv, x.data(), h, w, want.data(), sep, 2);
      sk::ConvParams alias;
      alias.residual = y.data();
      sk::conv2d(conv, x.data(), h, w, y.data(), alias, 2);
      CHECK(std::memcmp(y.data(), want.data(), y.size() * sizeof(float)) == 0);
    }
  }
}

namespace {

// The HWC im2col written out with plain loops (independent of the conv code): row (oy·ow + ox), column
// (ky·kw + kx)·cin + ci, zeros outside the image, relu'd when asked.
std::vector<float> explicit_im2col(const float* x, int h, int w, int cin, int k, int stride, int pad,
                                   bool relu) {
  const int oh = sk::conv2d_out_size(h, k, stride, pad), ow = sk::conv2d_out_size(w, k, stride, pad);
  const int64_t cols = static_cast<int64_t>(k) * k * cin;
  std::vector<float> a(static_cast<size_t>(oh) * ow * cols, 0.0f);
  for (int oy = 0; oy < oh; ++oy)
    for (int ox = 0; ox < ow; ++ox)
      for (int ky = 0; ky < k; ++ky)
        for (int kx = 0; kx < k; ++kx)
          for (int ci = 0; ci < cin; ++ci) {
            const int iy = oy * stride - pad + ky, ix = ox * stride - pad + kx;
            if (iy < 0 || iy >= h || ix < 0 || ix >= w) continue;
            const float v = x[(static_cast<int64_t>(iy) * w + ix) * cin + ci];
            a[(static_cast<int64_t>(oy) * ow + ox) * cols + (ky * k + kx) * cin + ci] = relu && v < 0 ? 0 : v;
          }
  return a;
}

}  // namespace

TEST_CASE("conv2d: bit-identical to the GEMM on the stored im2col (A by rows), any blocking, fp32 and bf16") {
  // K = 9·cin spans several K blocks whose edges cut the kw·cin runs at odd places with the small blocking;
  // 3×3 s1 (several parallel bands at 2 threads), 3×3 s2 with relu(in) and a residual, the 14×14 patch embed.
  IsaScope scope;
  const ConvCase cases[] = {{3, 1, 1, 40, 60, 67, 33, true, false, false, false},
                            {3, 2, 1, 13, 12, 33, 20, true, true, true, true},
                            {14, 14, 0, 28, 42, 3, 32, true, false, false, false}};
  for (sk::Isa isa : available_isas()) {
    REQUIRE(sk::set_isa(isa));
    for (sk::WType type : {sk::WType::f32, sk::WType::bf16})
      for (const ConvCase& t : cases) {
        const auto wts = sure::test::uniform_floats(static_cast<size_t>(t.cout) * t.cin * t.kh * t.kh, 51u);
        const auto bias = sure::test::uniform_floats(t.cout, 52u);
        const auto x = sure::test::uniform_floats(static_cast<size_t>(t.h) * t.w * t.cin, 53u);
        const sk::Conv2d conv =
            sk::pack_conv2d(wts.data(), bias.data(), t.cout, t.cin, t.kh, t.kh, t.stride, t.pad, type);
        const sk::GemmVariant* v = sk::select_variant(
            sk::gemm_variants(), [&](const sk::GemmVariant& g) { return sk::gemm_accepts(g, conv.w); });
        REQUIRE(v);
        const auto a = explicit_im2col(x.data(), t.h, t.w, t.cin, t.kh, t.stride, t.pad, t.relu_in);
        const int m = static_cast<int>(a.size() / conv.w.k());
        const auto res = sure::test::uniform_floats(static_cast<size_t>(m) * t.cout, 54u);
        sk::ConvParams p;
        p.act = t.relu_out ? sk::Act::relu : sk::Act::none;
        p.relu_input = t.relu_in;
        p.residual = t.residual ? res.data() : nullptr;
        const sk::Epilogue ep{bias.data(), p.act, nullptr, p.residual, t.cout};
        for (const sk::GemmBlocking& b :
             {v->blocking, sk::GemmBlocking{type == sk::WType::f32 ? 33 : 34, 2 * v->mr, v->panel}}) {
          const std::string name = v->info.name;
          CAPTURE(name);
          CAPTURE(b.kc);
          CAPTURE(t.kh);
          CAPTURE(t.stride);
          std::string err;
          REQUIRE(sk::set_gemm_blocking(name, b, &err));
          std::vector<float> want(static_cast<size_t>(m) * t.cout), y1(want.size()), y2(want.size());
          sk::gemm(m, a.data(), conv.w.k(), conv.w, want.data(), t.cout, ep, 1);
          sk::conv2d(conv, x.data(), t.h, t.w, y1.data(), p, 1);
          sk::conv2d(conv, x.data(), t.h, t.w, y2.data(), p, 2);
          CHECK(std::memcmp(y1.data(), want.data(), want.size() * sizeof(float)) == 0);
          CHECK(std::memcmp(y2.data(), want.data(), want.size() * sizeof(float)) == 0);
        }
        sk::reset_gemm_blocking();
      }
  }
}

TEST_CASE("conv2d: delta kernels pin down the OIHW layout and padding (independent of the reference)") {
  // cout = cin = 2; W[co][ci][ky][kx] = 1 only for ci = 1 - co at (ky, kx) = (0, 2): y[oy, ox, co] = x[oy −
  // 1, ox + 1, 1 − co] (zero outside), plus bias[co].
  const int h = 4, w = 5, c = 2;
  std::vector<float> wts(c * c * 9, 0.0f);
  for (int co = 0; co < c; ++co) wts[((co * c + (1 - co)) * 3 + 0) * 3 + 2] = 1.0f;
  const float bias[2] = {0.25f, -0.5f};
  std::vector<float> x(h * w * c);
  for (size_t i = 0; i < x.size(); ++i) x[i] = static_cast<float>(i + 1);
  const sk::Conv2d conv = sk::pack_conv2d(wts.data(), bias, c, c, 3, 3, 1, 1, sk::WType::f32);
  std::vector<float> y(h * w * c);
  sk::conv2d(conv, x.data(), h, w, y.data(), sk::Act::none, 1);
  for (int oy = 0; oy < h; ++oy)
    for (int ox = 0; ox < w; ++ox)
      for (int co = 0; co < c; ++co) {
        const int iy = oy - 1, ix = ox + 1;
        const float src = (iy >= 0 && ix < w) ? x[(iy * w + ix) * c + (1 - co)] : 0.0f;
        CHECK(y[(oy * w + ox) * c + co] == src + bias[co]);
      }
  // Stride 2: output (oy, ox) is centred on input (2·oy, 2·ox); a centre delta copies x[2oy, 2ox].
  std::vector<float> centre(c * c * 9, 0.0f);
  for (int co = 0; co < c; ++co) centre[((co * c + co) * 3 + 1) * 3 + 1] = 1.0f;
  const sk::Conv2d s2 = sk::pack_conv2d(centre.data(), nullptr, c, c, 3, 3, 2, 1, sk::WType::f32);
  const int oh = sk::conv2d_out_size(h, 3, 2, 1), ow = sk::conv2d_out_size(w, 3, 2, 1);
  CHECK(oh == 2);
  CHECK(ow == 3);
  std::vector<float> y2(oh * ow * c);
  sk::conv2d(s2, x.data(), h, w, y2.data(), sk::Act::none, 1);
  for (int oy = 0; oy < oh; ++oy)
    for (int ox = 0; ox < ow; ++ox)
      for (int co = 0; co < c; ++co) CHECK(y2[(oy * ow + ox) * c + co] == x[(2 * oy * w + 2 * ox) * c + co]);
}

TEST_CASE("conv_transpose2d (kernel == stride): every ISA vs the reference, threads, delta layout") {
  IsaScope scope;
  struct Case {
    int k, h, w, cin, cout;
    bool bias, relu;
  };
  std::vector<Case> cases;
  for (int k : {2, 4})
    for (int cin : {1, 3, 17, 32, 33}) {
      cases.push_back({k, 5, 7, cin, 17, true, false});
      cases.push_back({k, 1, 1, cin, 33, false, true});
    }
  cases.push_back({4, 27, 37, 32, 32, true, false});  // DPT layer-1 shape of the tiny model
  cases.push_back({2, 9, 3, 64, 40, true, true});
  cases.push_back(
      {4, 30, 40, 32, 64, true, false});  // 5 bands of 6 rows: the parallel-band path at 2 threads
  for (sk::Isa isa : available_isas()) {
    REQUIRE(sk::set_isa(isa));
    for (sk::WType type : {sk::WType::f32, sk::WType::bf16})
      for (const Case& t : cases) {
        const std::string isa_s = sk::isa_name(isa);
        CAPTURE(isa_s);
        const std::string type_s = type == sk::WType::f32 ? "f32" : "bf16";
        CAPTURE(type_s);
        CAPTURE(t.k);
        CAPTURE(t.h);
        CAPTURE(t.w);
        CAPTURE(t.cin);
        CAPTURE(t.cout);
        const auto wts =
            sure::test::uniform_floats(static_cast<size_t>(t.cin) * t.cout * t.k * t.k, 31u + t.cin);
        const auto bias = sure::test::uniform_floats(t.cout, 3u);
        const auto x = sure::test::uniform_floats(static_cast<size_t>(t.h) * t.w * t.cin, 9u + t.h);
        const float* b = t.bias ? bias.data() : nullptr;
        const sk::Act act = t.relu ? sk::Act::relu : sk::Act::none;
        const size_t n = static_cast<size_t>(t.h) * t.k * t.w * t.k * t.cout;
        std::vector<float> ref(n), scale(n), y1(n, 1e30f), y2(n, -1e30f);
        sk::conv_transpose2d_reference(wts.data(), b, t.cin, t.cout, t.k, x.data(), t.h, t.w, ref.data(),
                                       act);
        const auto aw = abs_of(wts), ax = abs_of(x), ab = abs_of(bias);
        sk::conv_transpose2d_reference(aw.data(), t.bias ? ab.data() : nullptr, t.cin, t.cout, t.k, ax.data(),
                                       t.h, t.w, scale.data(), sk::Act::none);
        const sk::ConvTranspose2d ct = sk::pack_conv_transpose2d(wts.data(), b, t.cin, t.cout, t.k, type);
        sk::conv_transpose2d(ct, x.data(), t.h, t.w, y1.data(), act, 1);
        sk::conv_transpose2d(ct, x.data(), t.h, t.w, y2.data(), act, 2);
        CHECK(worst_rel(y1, ref, scale) <= (type == sk::WType::f32 ? kConvF32Rel : kConvBf16Rel));
        CHECK(std::memcmp(y1.data(), y2.data(), n * sizeof(float)) == 0);
      }
  }
  // Delta: W[ci][co][dy][dx] = 1 only for (ci, co, dy, dx) = (1, 0, 1, 0): y[iy·2 + 1, ix·2, 0] = x[iy, ix,
  // 1], every other output equals its bias.
  const int k = 2, h = 3, w = 2, cin = 2, cout = 3;
  std::vector<float> wts(cin * cout * k * k, 0.0f);
  wts[((1 * cout + 0) * k + 1) * k + 0] = 1.0f;
  const float bias[3] = {0.5f, 1.5f, -2.0f};
  std::vector<float> x(h * w * cin);
  for (size_t i = 0; i < x.size(); ++i) x[i] = static_cast<float>(i) - 3.0f;
  const sk::ConvTranspose2d ct = sk::pack_conv_transpose2d(wts.data(), bias, cin, cout, k, sk::WType::f32);
  std::vector<float> y(h * k * w * k * cout);
  sk::conv_transpose2d(ct, x.data(), h, w, y.data(), sk::Act::none, 1);
  for (int oy = 0; oy < h * k; ++oy)
    for (int ox = 0; ox < w * k; ++ox)
      for (int co = 0; co < cout; ++co) {
        const bool hit = co == 0 && oy % k == 1 && ox % k == 0;
        const float want = bias[co] + (hit ? x[((oy / k) * w + ox / k) * cin + 1] : 0.0f);
        CHECK(y[(oy * w * k + ox) * cout + co] == want);
      }
}
