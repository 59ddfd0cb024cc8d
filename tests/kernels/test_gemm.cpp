// GEMM: every runnable variant of the registry (fp32 and bf16 weights), on every panel width of the table it
// can read, against the double-accumulating reference, on shapes that hit every edge path (M around the
// micro-tile heights 4/6/8/14 and task blocks, N around the 12/16/32/48-wide tiles and panels, odd K for
// bf16 pair padding), with every epilogue and small blockings (many K blocks and tasks), bit-identical
// across thread counts; an A given by rows (ARows) against the same A stored; the dispatch, forcing and the
// tuning file.
#include <doctest/doctest.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <cstring>
#include <limits>
#include <random>
#include <vector>

#include "kernels/cpu.h"
#include "kernels/gemm/gemm.h"
#include "kernels/gemm/gemm_kernels.h"
#include "kernels/tuning.h"
#include "tests/kernels/isa_scope.h"
#include "tests/random_data.h"

using namespace sure::kernels;

namespace {

using sure::test::available_isas;
using sure::test::IsaScope;

// Error bound per element: kTol × Σ_k |x_ik w_jk| (the conditioning of the dot product), plus epilogue
// rounding.
constexpr double kGemmF32Tol = 4e-6;

std::vector<float> bf16_round(std::vector<float> v) {
  for (auto& x : v) x = bf16_to_f32(f32_to_bf16(x));
  return v;
}

// The floating-point variants of the registry that run here (q8: tests/kernels/test_gemm_q8.cpp).
std::vector<const GemmVariant*> runnable_gemm_variants() {
  std::vector<const GemmVariant*> out;
  for (const GemmVariant& v : gemm_variants())
    if (runnable(v.info) && v.type != WType::q8) out.push_back(&v);
  return out;
}

struct Setup {
  const GemmVariant* v;
  int panel;  // packed panel width
  GemmBlocking b;
};

void check_case(const Setup& su, int m, int n, int k, int variant, std::mt19937& rng) {
  const GemmVariant& v = *su.v;
  const WType type = v.type;
  CAPTURE(v.info.name);
  CAPTURE(su.panel);
  CAPTURE(su.b.kc);
  CAPTURE(su.b.mc);
  CAPTURE(su.b.nc);
  CAPTURE(m);
  CAPTURE(n);
  CAPTURE(k);
  CAPTURE(variant);
  const int64_t ldx = k + 3, ldw = k + 1, ldy = n + 5;
  auto x = sure::test::normal_floats(size_t(m) * ldx, rng);
  auto w = sure::test::normal_floats(size_t(n) * ldw, rng, 1.f / std::sqrt(float(k)));
  auto bias = sure::test::normal_floats(n, rng, 0.1f);
  auto gamma = sure::test::normal_floats(n, rng, 0.5f);
  auto res = sure::test::normal_floats(size_t(m) * ldy, rng);
  Epilogue ep;
  if (variant >= 1) ep.bias = bias.data();
  if (variant == 2) ep.act = Act::gelu;
  if (variant == 3) ep.act = Act::relu, ep.gamma = gamma.data(), ep.residual = res.data(), ep.ldr = ldy;
  if (variant == 4) ep.act = Act::silu;

  const auto xr = type == WType::bf16 ? bf16_round(x) : x;
  const auto wr = type == WType::bf16 ? bf16_round(w) : w;
  std::vector<float> ref(size_t(m) * ldy, 0.f), mag(size_t(m) * ldy, 0.f);
  gemm_reference(m, n, k, xr.data(), ldx, wr.data(), ldw, ref.data(), ldy, ep);
  std::vector<float> ax(xr.size()), aw(wr.size());
  for (size_t i = 0; i < xr.size(); ++i) ax[i] = std::fabs(xr[i]);
  for (size_t i = 0; i < wr.size(); ++i) aw[i] = std::fabs(wr[i]);
  gemm_reference(m, n, k, ax.data(), ldx, aw.data(), ldw, mag.data(), ldy, {});

  const PackedMatrix pw = PackedMatrix::pack(w.data(), ldw, n, k, type, su.panel);
  std::vector<float> y1(size_t(m) * ldy, -7.f), y2(size_t(m) * ldy, -7.f);
  gemm_with(v, su.b, m, x.data(), ldx, pw, y1.data(), ldy, ep, 1);
  gemm_with(v, su.b, m, x.data(), ldx, pw, y2.data(), ldy, ep, 2);
  REQUIRE(y1 == y2);  // bit-identical whatever the thread count, padding untouched

  double worst = 0;
  for (int i = 0; i < m; ++i)
    for (int j = 0; j < ldy; ++j) {
      const size_t idx = size_t(i) * ldy + j;
      if (j >= n) {
        REQUIRE(y1[idx] == -7.f);  // never writes outside the valid region
        continue;
      }
      const double g = ep.gamma ? std::fabs(ep.gamma[j]) : 1.0;
      const double bound = kGemmF32Tol * (mag[idx] + 1.0) * std::max(1.0, g) * 1.2 + 1e-6;
      worst = std::max(worst, std::fabs(double(y1[idx]) - ref[idx]) / bound);
    }
  CHECK(worst <= 1.0);
}

// The panel widths of the table's variants that `v` can read (its own among them), widest first.
std::vector<int> readable_panels(const GemmVariant& v) {
  std::vector<int> out;
  for (const GemmVariant& o : gemm_variants())
    if (o.type != WType::q8 && o.panel % v.nr == 0 && std::find(out.begin(), out.end(), o.panel) == out.end())
      out.push_back(o.panel);
  std::sort(out.rbegin(), out.rend());
  return out;
}

// Every runnable variant on one m×n×k shape with its default blocking and with small blocks (several K
// blocks, partial sums accumulated in the task buffer, a partial last one; many M and N tasks), every
// epilogue.
void check_blockings(int m, int n, int k, std::mt19937& rng) {
  for (const GemmVariant* v : runnable_gemm_variants()) {
    const GemmBlocking small{v->type == WType::bf16 ? 34 : 33, 2 * v->mr, 2 * v->panel};
    for (const GemmBlocking& b : {v->blocking, small})
      for (int variant = 0; variant < 5; ++variant) check_case({v, v->panel, b}, m, n, k, variant, rng);
  }
}

}  // namespace

TEST_CASE("gemm: every variant matches the reference on edge shapes, on every panel width it can read") {
  std::mt19937 rng(7);
  const auto variants = runnable_gemm_variants();
  REQUIRE(variants.size() >= 2);  // at least the fp32 and bf16 references
  for (const GemmVariant* v : variants)
    for (int panel : readable_panels(*v))
      for (int m : {1, 5, 8, 13, 14, 15, 29, 57, 113})
        for (int n : {1, 15, 16, 17, 31, 32, 33, 47, 48, 49, 257})
          for (int k : {1, 3, 16, 17, 96}) check_case({v, panel, v->blocking}, m, n, k, (m + n + k) % 5, rng);
}

TEST_CASE("gemm: every variant on a small shape, default and small blockings, all epilogues") {
  // The blocking paths of the model-like case below at a fifteenth of its multiply-adds (the emulated CI runs
  // this one): with every small blocking at least 3 M and 3 N blocks and 9 K blocks, the last one partial;
  // with NEON's default (kc 256, nc 192) 2 K and 2 N blocks; k odd (bf16 pair padding).
  std::mt19937 rng(12);
  check_blockings(57, 200, 301, rng);
}

TEST_CASE("gemm: every variant on a model-like shape, default and small blockings, all epilogues") {
  std::mt19937 rng(11);
  check_blockings(231, 300, 769, rng);
}

TEST_CASE(
    "gemm: dispatch runs the first runnable variant, or the forced one; the tuning file sets blocking") {
  IsaScope guard;
  std::mt19937 rng(5);
  const int m = 50, n = 70, k = 300;
  auto x = sure::test::normal_floats(size_t(m) * k, rng), w = sure::test::normal_floats(size_t(n) * k, rng);
  for (Isa isa : available_isas()) {
    CAPTURE(isa_name(isa));
    REQUIRE(set_isa(isa));
    for (WType type : {WType::f32, WType::bf16}) {
      const PackedMatrix pw = PackedMatrix::pack(w.data(), k, n, k, type);
      const GemmVariant* best = nullptr;
      for (const GemmVariant& v : gemm_variants())
        if (!best && runnable(v.info) && gemm_accepts(v, pw)) best = &v;
      REQUIRE(best);
      if (type == WType::f32) CHECK(best->info.isa == isa);  // every level has its own fp32 GEMM
      CHECK(pw.panel() == best->panel);
      std::vector<float> y(size_t(m) * n), want(size_t(m) * n);
      gemm(m, x.data(), k, pw, y.data(), n, {}, 2);
      gemm_with(*best, best->blocking, m, x.data(), k, pw, want.data(), n, {}, 1);
      CHECK(y == want);
      // Each forced variant is the one that runs.
      for (const GemmVariant& v : gemm_variants()) {
        if (!runnable(v.info) || !gemm_accepts(v, pw)) continue;
        ScopedVariant force(v.info.name);
        gemm(m, x.data(), k, pw, y.data(), n, {}, 2);
        gemm_with(v, v.blocking, m, x.data(), k, pw, want.data(), n, {}, 1);
        CHECK_MESSAGE(y == want, v.info.name);
      }
      // A tuned blocking is the one that runs.
      std::string err;
      const GemmBlocking tuned{64, best->mr, best->panel};
      REQUIRE_MESSAGE(apply_tuning("# test\n" + tuning_line(*best, tuned) + "\n", &err), err);
      CHECK(gemm_blocking(*best).kc == 64);
      gemm(m, x.data(), k, pw, y.data(), n, {}, 2);
      gemm_with(*best, tuned, m, x.data(), k, pw, want.data(), n, {}, 1);
      CHECK(y == want);
      reset_gemm_blocking();
      CHECK(gemm_blocking(*best).kc == best->blocking.kc);
    }
  }
}

TEST_CASE("tuning file: malformed lines are refused with the line number, nothing applied") {
  const GemmVariant& v = gemm_variants()[0];
  const std::string good = tuning_line(v, v.blocking);
  std::string err;
  for (const std::string& bad :
       {std::string("nonexistent_variant kc=256 mc=64 nc=256"), std::string(v.info.name) + " kc=256 mc=64",
        std::string(v.info.name) + " kc=256 mc=64 nc=256 extra",
        std::string(v.info.name) + " kc=2x mc=1 nc=1",
        std::string(v.info.name) + " kc=8 mc=" + std::to_string(v.mr) + " nc=" + std::to_string(v.panel),
        std::string(v.info.name) + " kc=256 mc=" + std::to_string(v.mr + 1) +
            " nc=" + std::to_string(v.panel),
        std::string(v.info.name) + " kc=256 mc=" + std::to_string(v.mr) +
            " nc=" + std::to_string(v.panel + 1),
        std::string(v.info.name) + " kc=256 mc=" + std::to_string(v.mr) + " nc=99999999999"}) {
    CAPTURE(bad);
    const std::string text = "# header\n" + good + "\n\n" + bad + "\n";
    err.clear();
    CHECK_FALSE(apply_tuning(text, &err));
    CHECK(err.rfind("line 4: ", 0) == 0);
    CHECK(gemm_blocking(v).kc == v.blocking.kc);  // all or nothing: the good line 2 was not applied either
  }
  const GemmBlocking other{v.blocking.kc + 2, v.blocking.mc, v.blocking.nc};
  CHECK(apply_tuning(tuning_line(v, other) + "  # comment\n", &err));
  CHECK(gemm_blocking(v).kc == other.kc);
  reset_gemm_blocking();
}

TEST_CASE("gemm: in-place residual (y aliases the residual) equals the out-of-place result") {
  IsaScope guard;
  std::mt19937 rng(3);
  const int m = 37, n = 70, k = 50;
  auto x = sure::test::normal_floats(size_t(m) * k, rng), w = sure::test::normal_floats(size_t(n) * k, rng),
       g = sure::test::normal_floats(n, rng);
  auto res = sure::test::normal_floats(size_t(m) * n, rng);
  for (Isa isa : available_isas()) {
    CAPTURE(isa_name(isa));
    REQUIRE(set_isa(isa));
    const PackedMatrix pw = PackedMatrix::pack(w.data(), k, n, k, WType::f32);
    std::vector<float> out(size_t(m) * n), inplace = res;
    gemm(m, x.data(), k, pw, out.data(), n, {nullptr, Act::gelu, g.data(), res.data(), n}, 2);
    gemm(m, x.data(), k, pw, inplace.data(), n, {nullptr, Act::gelu, g.data(), inplace.data(), n}, 2);
    CHECK(out == inplace);
  }
}

namespace {

// An ARows source over a stored matrix that also records any request outside [0, m) × [0, k).
struct StoredRows {
  const float* x;
  int64_t ldx;
  int m, k;
  mutable std::atomic<bool> out_of_range{false};
};

void fill_stored(const void* ctx, int i0, int rows, int64_t k0, int n, float* out) {
  const StoredRows& s = *static_cast<const StoredRows*>(ctx);
  if (i0 < 0 || rows < 1 || i0 + rows > s.m || k0 < 0 || n < 1 || k0 + n > s.k) s.out_of_range = true;
  for (int r = 0; r < rows; ++r)
    for (int j = 0; j < n; ++j) out[int64_t(r) * n + j] = s.x[(i0 + r) * s.ldx + k0 + j];
}

}  // namespace

TEST_CASE("gemm: an A given by rows (ARows) equals the same A stored, bit for bit, every variant and type") {
  std::mt19937 rng(21);
  for (const GemmVariant& v : gemm_variants()) {
    if (!runnable(v.info)) continue;
    const int kc_small = v.type == WType::q8 ? 32 : v.type == WType::bf16 ? 34 : 33;
    for (const GemmBlocking& b : {v.blocking, GemmBlocking{kc_small, 2 * v.mr, v.panel}})
      for (auto [m, n, k] : {std::array<int, 3>{1, 17, 5}, {13, 33, 97}, {61, 40, 131}}) {
        CAPTURE(v.info.name);
        CAPTURE(b.kc);
        CAPTURE(m);
        CAPTURE(k);
        const int64_t ldx = k + 3;
        auto x = sure::test::normal_floats(size_t(m) * ldx, rng);
        auto w = sure::test::normal_floats(size_t(n) * k, rng);
        auto bias = sure::test::normal_floats(n, rng);
        const PackedMatrix pw = PackedMatrix::pack(w.data(), k, n, k, v.type, v.panel);
        const Epilogue ep{bias.data(), Act::gelu, nullptr, nullptr, 0};
        const StoredRows src{x.data(), ldx, m, k};
        std::vector<float> want(size_t(m) * n), got1(want.size(), -7.f), got2(want.size(), -7.f);
        gemm_with(v, b, m, x.data(), ldx, pw, want.data(), n, ep, 1);
        gemm_with(v, b, m, ARows{fill_stored, &src}, pw, got1.data(), n, ep, 1);
        gemm_with(v, b, m, ARows{fill_stored, &src}, pw, got2.data(), n, ep, 2);
        CHECK_FALSE(src.out_of_range.load());
        CHECK(std::memcmp(got1.data(), want.data(), want.size() * sizeof(float)) == 0);
        CHECK(std::memcmp(got2.data(), want.data(), want.size() * sizeof(float)) == 0);
      }
  }
}

TEST_CASE("bf16 conversion rounds to nearest even and keeps NaN") {
  CHECK(f32_to_bf16(1.0f) == 0x3f80);
  // 1 + 2^-8 is exactly halfway between two bf16 values: ties go to the even mantissa (1.0).
  CHECK(f32_to_bf16(1.00390625f) == 0x3f80);
  // 1 + 3·2^-8 is halfway too: rounds up to the even 1 + 2^-6.
  CHECK(f32_to_bf16(1.01171875f) == 0x3f82);
  CHECK(std::isnan(bf16_to_f32(f32_to_bf16(std::nanf("")))));
  CHECK(bf16_to_f32(f32_to_bf16(-2.5f)) == -2.5f);
}

TEST_CASE("bf16 array conversion equals the scalar one bit for bit") {
  std::mt19937 rng(5);
  std::vector<float> x = sure::test::normal_floats(1000, rng, 100.f);
  x[0] = std::nanf("");
  x[1] = -std::numeric_limits<float>::infinity();
  x[2] = std::numeric_limits<float>::denorm_min();
  x[3] = 1.00390625f;
  x[4] = -0.0f;
  x[5] = std::numeric_limits<float>::max();
  std::vector<uint16_t> y(x.size() + 1, 0xdead);
  f32_to_bf16_n(x.data(), y.data(), int64_t(x.size()));
  for (size_t i = 0; i < x.size(); ++i) REQUIRE(y[i] == f32_to_bf16(x[i]));
  CHECK(y.back() == 0xdead);  // writes exactly n values
}

// Each bf16 A packer rounds as f32_to_bf16 does, bit for bit: packing x equals packing x already rounded by
// the scalar conversion (which leaves bf16 values unchanged), on ties, NaN, infinities, denormals and signed
// zeros, with missing rows and an odd kvalid (the padding column zero in both).
TEST_CASE("gemm: every bf16 A packer rounds like f32_to_bf16") {
  std::mt19937 rng(17);
  const int kvalid = 37, kpairs = 19, ldx = 41;
  std::vector<float> x = sure::test::normal_floats(size_t(16) * ldx, rng, 100.f);
  const float specials[] = {std::nanf(""),
                            -std::numeric_limits<float>::infinity(),
                            std::numeric_limits<float>::denorm_min(),
                            1.00390625f,
                            1.01171875f,
                            -0.0f,
                            std::numeric_limits<float>::max(),
                            -1.00390625f};
  for (size_t i = 0; i < std::size(specials); ++i) x[i * 7] = specials[i];
  std::vector<float> rounded(x.size());
  for (size_t i = 0; i < x.size(); ++i) rounded[i] = bf16_to_f32(f32_to_bf16(x[i]));
  int checked = 0;
  for (const GemmVariant* v : runnable_gemm_variants()) {
    if (!v->pack_bf16) continue;
    CAPTURE(v->info.name);
    for (int rows = 1; rows <= v->mr; ++rows) {
      const size_t words = size_t(kpairs) * v->mr * v->a_words;
      std::vector<uint32_t> a(words, 0xdeadbeef), b(words, 0xdeadbeef);
      v->pack_bf16(x.data(), ldx, rows, kvalid, kpairs, a.data());
      v->pack_bf16(rounded.data(), ldx, rows, kvalid, kpairs, b.data());
      REQUIRE(a == b);
    }
    ++checked;
  }
  MESSAGE(checked << " bf16 A packer(s) checked");
}
