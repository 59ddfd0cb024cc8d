// q8 GEMM (8-bit weights and activations, blocks of 32 along K): the quantiser; every runnable q8
// micro-kernel's int32 dot products exact on extreme values (a = -128 and ±127, b = ±127: the AVX2 maddubs
// pairs at their largest); every runnable q8 variant bit-identical to the scalar one through the driver (edge
// shapes, padding, several K blocks, every epilogue, 1 and 2 threads); the result within the quantisation
// error bound of the exact product; packing pre-quantised weights; the dispatch.
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <random>
#include <stdexcept>
#include <vector>

#include "kernels/gemm/gemm.h"
#include "kernels/gemm/gemm_kernels.h"
#include "kernels/registry.h"

using namespace sure::kernels;

namespace {

std::vector<const GemmVariant*> q8_variants() {
  std::vector<const GemmVariant*> out;
  for (const GemmVariant& v : gemm_variants())
    if (v.type == WType::q8 && runnable(v.info)) out.push_back(&v);
  return out;
}

const GemmVariant& q8_scalar() {
  for (const GemmVariant& v : gemm_variants())
    if (v.type == WType::q8 && v.info.isa == Isa::scalar) return v;
  throw std::logic_error("no scalar q8 variant");
}

std::vector<float> random_vec(size_t n, std::mt19937& rng, float scale = 1.f) {
  std::normal_distribution<float> d(0.f, scale);
  std::vector<float> v(n);
  for (auto& x : v) x = d(rng);
  return v;
}

}  // namespace

TEST_CASE("gemm q8: the quantiser maps max|x| to ±127, rounds to nearest even, zero-fills the block") {
  std::vector<float> x(32);
  for (int i = 0; i < 32; ++i) x[i] = float(i - 16) * 0.25f;  // max |x| = 4: s = 4/127
  int8_t q[32];
  const float s = quantize_q8_block(x.data(), 32, q);
  CHECK(s == 4.f / 127.f);
  CHECK(q[0] == -127);
  for (int i = 0; i < 32; ++i) CHECK(std::fabs(q[i] * s - x[i]) <= s / 2 * 1.0001f);
  // 127 / 254 = 0.5 exactly halfway: ties to even (0); 1.5 → 2.
  const float h[3] = {-254.f, 127.f, 381.f};
  const float s2 = quantize_q8_block(h, 3, q);
  CHECK(s2 == 381.f / 127.f);
  CHECK(q[0] == -85);  // -254 / 3 = -84.67
  CHECK(q[1] == 42);   // 42.33
  CHECK(q[2] == 127);
  for (int i = 3; i < 32; ++i) CHECK(q[i] == 0);
  const float half[2] = {1.f, 254.f};  // 1 · 127/254 = 0.5 → 0 (even)
  quantize_q8_block(half, 2, q);
  CHECK(q[0] == 0);
  const float zero[4] = {0.f, -0.f, 0.f, 0.f};
  CHECK(quantize_q8_block(zero, 4, q) == 0.f);
  for (int i = 0; i < 32; ++i) CHECK(q[i] == 0);
}

// A micro-kernel on hand-made packed blocks with unit scales: the tile must be the exact integer dot.
TEST_CASE("gemm q8: every micro-kernel's int32 dot is exact on extreme values") {
  std::mt19937 rng(21);
  const int kblocks = 3;
  for (const GemmVariant* v : q8_variants())
    for (int ldb : {v->nr, 2 * v->nr})
      for (int pattern = 0; pattern < 4; ++pattern) {
        CAPTURE(v->info.name);
        CAPTURE(ldb);
        CAPTURE(pattern);
        const int mr = v->mr, nr = v->nr, arow = gemm_detail::q8_a_bytes(*v);
        std::vector<int8_t> a(size_t(kblocks) * arow * mr), b(size_t(kblocks) * 36 * ldb);
        std::vector<int> av(size_t(mr) * 32 * kblocks), bv(size_t(ldb) * 32 * kblocks);  // [row][k], [col][k]
        std::uniform_int_distribution<int> any(-128, 127), wgt(-127, 127), coin(0, 1);
        for (int r = 0; r < mr; ++r)
          for (int k = 0; k < 32 * kblocks; ++k)
            av[r * 32 * kblocks + k] = pattern == 0   ? -128
                                       : pattern == 1 ? (coin(rng) ? -128 : 127)
                                       : pattern == 2 ? 127
                                                      : any(rng);
        for (int j = 0; j < ldb; ++j)
          for (int k = 0; k < 32 * kblocks; ++k)
            bv[j * 32 * kblocks + k] = pattern == 0   ? 127
                                       : pattern == 1 ? (coin(rng) ? -127 : 127)
                                       : pattern == 2 ? -127
                                                      : wgt(rng);
        for (int kb = 0; kb < kblocks; ++kb) {
          int8_t* ab = a.data() + kb * arow * mr;
          int8_t* bb = b.data() + kb * 36 * ldb;
          for (int k = 0; k < 32; ++k) {
            for (int r = 0; r < mr; ++r)
              ab[4 * ((k / 4) * mr + r) + k % 4] = int8_t(av[r * 32 * kblocks + kb * 32 + k]);
            for (int j = 0; j < ldb; ++j)
              bb[4 * ((k / 4) * ldb + j) + k % 4] = int8_t(bv[j * 32 * kblocks + kb * 32 + k]);
          }
          const float one = 1.f;
          for (int r = 0; r < mr; ++r) std::memcpy(ab + 32 * mr + 4 * r, &one, 4);
          for (int j = 0; j < ldb; ++j) std::memcpy(bb + 32 * ldb + 4 * j, &one, 4);
        }
        if (v->q8_row_sums) gemm_detail::q8_add_row_sums(mr, 32 * kblocks, a.data());
        const int col0 = ldb - nr;  // the last slice of the panel
        const int64_t ldt = 48;
        for (bool accumulate : {false, true}) {
          std::vector<float> tile(size_t(mr) * ldt, 3.f);
          v->q8(kblocks, a.data(), b.data() + 4 * col0, ldb, tile.data(), ldt, accumulate);
          for (int r = 0; r < mr; ++r)
            for (int j = 0; j < nr; ++j) {
              int64_t dot = 0;
              for (int k = 0; k < 32 * kblocks; ++k)
                dot += int64_t(av[r * 32 * kblocks + k]) * bv[(col0 + j) * 32 * kblocks + k];
              REQUIRE(tile[r * ldt + j] == float(dot) + (accumulate ? 3.f : 0.f));
            }
          for (int j = nr; j < ldt; ++j) REQUIRE(tile[j] == 3.f);  // nothing outside the tile
        }
      }
}

TEST_CASE("gemm q8: every variant equals the scalar one bit for bit on edge shapes, any thread count") {
  std::mt19937 rng(23);
  const GemmVariant& ref = q8_scalar();
  for (const GemmVariant* v : q8_variants())
    for (const GemmBlocking& blk : {v->blocking, GemmBlocking{64, 2 * v->mr, 2 * v->panel}})
      for (int m : {1, 5, 13, 57})
        for (int n : {1, 17, 33, 257})
          for (int k : {1, 31, 33, 100}) {
            CAPTURE(v->info.name);
            CAPTURE(blk.kc);
            CAPTURE(m);
            CAPTURE(n);
            CAPTURE(k);
            const int64_t ldx = k + 3, ldw = k + 1, ldy = n + 5;
            auto x = random_vec(size_t(m) * ldx, rng), w = random_vec(size_t(n) * ldw, rng, 0.1f);
            auto bias = random_vec(n, rng), gamma = random_vec(n, rng),
                 res = random_vec(size_t(m) * ldy, rng);
            Epilogue ep;
            const int e = (m + n + k) % 3;
            if (e >= 1) ep.bias = bias.data(), ep.act = Act::gelu;
            if (e == 2) ep.gamma = gamma.data(), ep.residual = res.data(), ep.ldr = ldy;
            const PackedMatrix pw = PackedMatrix::pack(w.data(), ldw, n, k, WType::q8, v->panel);
            std::vector<float> y1(size_t(m) * ldy, -7.f), y2 = y1, want = y1;
            gemm_with(*v, blk, m, x.data(), ldx, pw, y1.data(), ldy, ep, 1);
            gemm_with(*v, blk, m, x.data(), ldx, pw, y2.data(), ldy, ep, 2);
            gemm_with(ref, blk, m, x.data(), ldx, pw, want.data(), ldy, ep, 1);
            REQUIRE(y1 == y2);
            REQUIRE(y1 == want);  // includes the padding columns, left at -7
          }
}

// |x·w − x̂·ŵ| per element ≤ Σ_k (|x| e_w + |ŵ| e_x) with e = s / 2 the rounding of each quantised value (its
// block's scale), plus fp32 rounding of the block sums.
// A variant's own A packer against the layout built with quantize_q8_block: ties (x · 127 / max exactly
// halfway), a zero row, partial blocks and missing rows.
TEST_CASE("gemm q8: every variant's A packer writes the bytes of quantize_q8_block") {
  std::mt19937 rng(29);
  for (const GemmVariant* v : q8_variants()) {
    if (!v->pack_q8) continue;
    CAPTURE(v->info.name);
    const int mr = v->mr, kc = 96, ldx = 101, arow = gemm_detail::q8_a_bytes(*v);
    for (int rows = 1; rows <= mr; ++rows)
      for (int kvalid : {96, 70, 32, 5}) {
        CAPTURE(rows);
        CAPTURE(kvalid);
        auto x = random_vec(size_t(mr) * ldx, rng);
        x[0] = 254.f;  // max: 127 / 254 = 0.5, so the odd values below land halfway (ties to even)
        for (int k = 1; k < 32; ++k) x[k] = float(2 * (k % 7) + 1) * (k % 2 ? 1.f : -1.f);
        if (mr > 1)
          for (int k = 0; k < ldx; ++k) x[ldx + k] = 0.f;
        std::vector<int8_t> got(size_t(kc / 32) * arow * mr, 99), want(got.size(), 0);
        v->pack_q8(x.data(), ldx, rows, kvalid, kc, got.data());
        int8_t q[32];
        for (int kb = 0; kb < kc / 32; ++kb)
          for (int r = 0; r < mr; ++r) {
            const int n = r < rows ? std::clamp(kvalid - 32 * kb, 0, 32) : 0;
            const float s = quantize_q8_block(x.data() + r * ldx + 32 * kb, n, q);
            int8_t* blk = want.data() + kb * arow * mr;
            std::memcpy(blk + 32 * mr + 4 * r, &s, 4);
            for (int k = 0; k < 32; ++k) blk[4 * ((k / 4) * mr + r) + k % 4] = q[k];
          }
        if (v->q8_row_sums)  // the driver writes the row sums after the packer
          for (std::vector<int8_t>* p : {&got, &want}) gemm_detail::q8_add_row_sums(mr, kc, p->data());
        for (size_t i = 0; i < got.size(); ++i) REQUIRE(int(got[i]) == int(want[i]));
      }
  }
}

// The row sums of the VNNI variants' A (gemm_kernels.h): −128 · Σa of each row and block, after the scales.
TEST_CASE("gemm q8: q8_add_row_sums writes -128 times each row's block sum after the scales") {
  const int mr = 3, kc = 64;
  std::vector<int8_t> a(size_t(kc / 32) * 40 * mr, 5);
  for (int kb = 0; kb < kc / 32; ++kb)
    for (int k = 0; k < 32; ++k)
      for (int r = 0; r < mr; ++r)
        a[kb * 40 * mr + 4 * ((k / 4) * mr + r) + k % 4] = int8_t(r == 1 ? -128 : k - kb);
  const std::vector<int8_t> before = a;
  gemm_detail::q8_add_row_sums(mr, kc, a.data());
  for (int kb = 0; kb < kc / 32; ++kb) {
    const int8_t* blk = a.data() + kb * 40 * mr;
    for (int r = 0; r < mr; ++r) {
      int32_t sum;
      std::memcpy(&sum, blk + 36 * mr + 4 * r, 4);
      CHECK(sum == -128 * (r == 1 ? -128 * 32 : 496 - 32 * kb));  // Σ_k (k − kb) = 496 − 32 kb
    }
    for (int i = 0; i < 36 * mr; ++i) REQUIRE(blk[i] == before[kb * 40 * mr + i]);  // values, scales kept
  }
}

TEST_CASE("gemm q8: within the quantisation bound of the exact product (outliers kept to their block)") {
  std::mt19937 rng(29);
  const int m = 37, n = 45, k = 300;
  auto x = random_vec(size_t(m) * k, rng), w = random_vec(size_t(n) * k, rng, 0.05f);
  x[5 * k + 7] = 200.f;  // an activation outlier: only its own block of 32 loses resolution
  const PackedMatrix pw = PackedMatrix::pack(w.data(), k, n, k, WType::q8);
  std::vector<float> y(size_t(m) * n), ref(size_t(m) * n);
  gemm(m, x.data(), k, pw, y.data(), n, {}, 2);
  gemm_reference(m, n, k, x.data(), k, w.data(), k, ref.data(), n, {});
  const int kb = (k + 31) / 32;
  std::vector<float> sx(size_t(m) * kb), sw(size_t(n) * kb), wq(size_t(n) * k);
  int8_t q[32];
  for (int i = 0; i < m; ++i)
    for (int b = 0; b < kb; ++b)
      sx[i * kb + b] = quantize_q8_block(&x[i * k + b * 32], std::min(32, k - b * 32), q);
  for (int j = 0; j < n; ++j)
    for (int b = 0; b < kb; ++b) {
      const int len = std::min(32, k - b * 32);
      sw[j * kb + b] = quantize_q8_block(&w[j * k + b * 32], len, q);
      for (int t = 0; t < len; ++t) wq[j * k + b * 32 + t] = q[t] * sw[j * kb + b];
    }
  double worst = 0;
  for (int i = 0; i < m; ++i)
    for (int j = 0; j < n; ++j) {
      double bound = 0, mag = 0;
      for (int p = 0; p < k; ++p) {
        const double ex = sx[i * kb + p / 32] / 2, ew = sw[j * kb + p / 32] / 2;
        bound += std::fabs(x[i * k + p]) * ew + std::fabs(wq[j * k + p]) * ex;
        mag += std::fabs(x[i * k + p] * w[j * k + p]);
      }
      const double err = std::fabs(double(y[i * n + j]) - ref[i * n + j]);
      worst = std::max(worst, err / (bound + 1e-6 * mag + 1e-30));
    }
  CHECK(worst <= 1.0);
  CHECK(worst > 0.01);  // the bound is not vacuous: the quantisation error is of its order
}

TEST_CASE(
    "gemm q8: packing pre-quantised weights gives the same matrix; dispatch runs the best or the forced") {
  std::mt19937 rng(31);
  const int m = 20, n = 50, k = 70, kb = 3;
  auto x = random_vec(size_t(m) * k, rng), w = random_vec(size_t(n) * k, rng);
  const PackedMatrix pw = PackedMatrix::pack(w.data(), k, n, k, WType::q8);
  std::vector<int8_t> q(size_t(n) * kb * 32);
  std::vector<float> s(size_t(n) * kb);
  for (int j = 0; j < n; ++j)
    for (int b = 0; b < kb; ++b)
      s[j * kb + b] = quantize_q8_block(&w[j * k + b * 32], std::min(32, k - b * 32), &q[(j * kb + b) * 32]);
  const PackedMatrix pq = PackedMatrix::pack_q8(q.data(), kb * 32, s.data(), n, k);
  REQUIRE(pq.bytes() == pw.bytes());
  CHECK(pq.bytes() == int64_t((n + 15) / 16) * 16 * kb * 36);
  CHECK(std::memcmp(pq.data(), pw.data(), size_t(pw.bytes())) == 0);
  const auto variants = q8_variants();
  REQUIRE(!variants.empty());
  std::vector<float> y(size_t(m) * n), want(size_t(m) * n);
  gemm(m, x.data(), k, pw, y.data(), n, {}, 2);
  gemm_with(*variants.front(), variants.front()->blocking, m, x.data(), k, pw, want.data(), n, {}, 1);
  CHECK(y == want);
  for (const GemmVariant* v : variants) {
    ScopedVariant force(v->info.name);
    std::vector<float> yf(size_t(m) * n);
    gemm(m, x.data(), k, pw, yf.data(), n, {}, 2);
    gemm_with(*v, v->blocking, m, x.data(), k, pw, want.data(), n, {}, 1);
    CHECK_MESSAGE(yf == want, v->info.name);
  }
}
