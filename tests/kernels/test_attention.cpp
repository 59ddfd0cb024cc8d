// Fused attention: the reference against a naive double-precision softmax(QKᵀ)V, and every ISA variant
// against the reference over shapes that hit every remainder path (query groups/tasks, key blocks, segments,
// masks, bf16).
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "kernels/attention/attention.h"
#include "kernels/attention/attention_kernels.h"
#include "kernels/cpu.h"

namespace sk = sure::kernels;

namespace {

// Outputs are convex combinations of V values in [-1, 1]: fp32 scores/exp/sums vs double.
constexpr double kAttnTolAbs = 2e-5, kAttnTolRel = 1e-4;
// attention_reference (double accumulation) vs the naive double implementation below.
constexpr double kRefTol = 1e-6;

uint16_t to_bf16(float f) {  // round to nearest even (test data has no NaN)
  uint32_t b;
  std::memcpy(&b, &f, 4);
  b += 0x7fffu + ((b >> 16) & 1u);
  return static_cast<uint16_t>(b >> 16);
}

float from_bf16(uint16_t h) {
  const uint32_t b = static_cast<uint32_t>(h) << 16;
  float f;
  std::memcpy(&f, &b, 4);
  return f;
}

enum class MaskKind { none, dense, block_causal, both };

const char* mask_name(MaskKind m) {
  switch (m) {
    case MaskKind::none:
      return "none";
    case MaskKind::dense:
      return "dense";
    case MaskKind::block_causal:
      return "block_causal";
    case MaskKind::both:
      return "both";
  }
  return "?";
}

// Owns every buffer of one attention problem.
struct Problem {
  int64_t nq = 0, nk = 0;
  int heads = 0, d = 0;
  int64_t q_ld = 0, kv_ld = 0, out_ld = 0, kv_ld_q8 = 0;
  sk::KvType type = sk::KvType::f32;
  std::vector<float> q;
  std::vector<std::vector<float>> kf, vf;     // per segment, fp32 (bf16-representable when type == bf16)
  std::vector<std::vector<uint16_t>> kh, vh;  // per segment, bf16 bits
  std::vector<std::vector<uint8_t>> kq, vq;   // per segment, q8 rows (values, then a scale per head)
  std::vector<sk::KvSegment> segs;
  std::vector<uint8_t> dense;
  sk::AttentionMask mask;
  bool use_mask = false;

  sk::AttentionArgs args(float* out) const {
    sk::AttentionArgs a;
    a.q = q.data();
    a.q_ld = q_ld;
    a.nq = nq;
    a.heads = heads;
    a.head_dim = d;
    a.segments = segs.data();
    a.nseg = static_cast<int>(segs.size());
    a.kv_type = type;
    a.scale = 1.0f / std::sqrt(static_cast<float>(d));
    a.mask = use_mask ? &mask : nullptr;
    a.out = out;
    a.out_ld = out_ld;
    return a;
  }
};

Problem make_problem(int64_t nq, const std::vector<int64_t>& seg_tokens, int heads, int d, sk::KvType type,
                     MaskKind mk, std::mt19937& rng) {
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  Problem p;
  p.nq = nq;
  p.heads = heads;
  p.d = d;
  p.type = type;
  p.q_ld = heads * d + 5;
  p.kv_ld = heads * d + 3;
  p.out_ld = heads * d + 7;
  p.kv_ld_q8 = heads * (d + 4) + 3;  // bytes
  p.q.resize(nq * p.q_ld);
  for (auto& v : p.q) v = 2.0f * u(rng);  // spread the scores so the softmax is not flat
  for (int64_t t : seg_tokens) {
    std::vector<float> k(t * p.kv_ld), v(t * p.kv_ld);
    std::vector<uint16_t> k16(k.size()), v16(v.size());
    for (size_t i = 0; i < k.size(); ++i) {
      k[i] = 2.0f * u(rng);
      v[i] = u(rng);
      k16[i] = to_bf16(k[i]);
      v16[i] = to_bf16(v[i]);
      if (type == sk::KvType::bf16) {
        k[i] = from_bf16(k16[i]);
        v[i] = from_bf16(v16[i]);
      }
    }
    // q8 rows of kv_ld_q8 bytes: per head, max|x| / 127 and round(x / s); kf/vf then hold q·s.
    const int64_t lq = p.kv_ld_q8;
    std::vector<uint8_t> kq(t * lq, 0xEE), vq(t * lq, 0xEE);
    for (int64_t r = 0; r < t && type == sk::KvType::q8; ++r)
      for (int h = 0; h < heads; ++h)
        for (auto [x, qrow] : {std::pair{k.data(), kq.data()}, std::pair{v.data(), vq.data()}}) {
          float* xs = x + r * p.kv_ld + h * d;
          int8_t* q8 = reinterpret_cast<int8_t*>(qrow + r * lq) + h * d;
          float amax = 0;
          for (int c = 0; c < d; ++c) amax = std::max(amax, std::fabs(xs[c]));
          const float sc = amax / 127.f;
          for (int c = 0; c < d; ++c) {
            q8[c] = static_cast<int8_t>(std::lrint(amax > 0 ? xs[c] * (127.f / amax) : 0.f));
            xs[c] = float(q8[c]) * sc;
          }
          std::memcpy(qrow + r * lq + heads * d + 4 * h, &sc, 4);
        }
    p.kq.push_back(std::move(kq));
    p.vq.push_back(std::move(vq));
    p.kf.push_back(std::move(k));
    p.vf.push_back(std::move(v));
    p.kh.push_back(std::move(k16));
    p.vh.push_back(std::move(v16));
    p.nk += t;
  }
  for (size_t s = 0; s < seg_tokens.size(); ++s) {
    sk::KvSegment seg;
    seg.tokens = seg_tokens[s];
    seg.ld_token = type == sk::KvType::q8 ? p.kv_ld_q8 : p.kv_ld;
    seg.k = type == sk::KvType::f32    ? static_cast<const void*>(p.kf[s].data())
            : type == sk::KvType::bf16 ? static_cast<const void*>(p.kh[s].data())
                                       : p.kq[s].data();
    seg.v = type == sk::KvType::f32    ? static_cast<const void*>(p.vf[s].data())
            : type == sk::KvType::bf16 ? static_cast<const void*>(p.vh[s].data())
                                       : p.vq[s].data();
    p.segs.push_back(seg);
  }
  p.use_mask = mk != MaskKind::none;
  if (mk == MaskKind::dense || mk == MaskKind::both) {
    const int64_t ld = p.nk + 2;
    p.dense.assign(nq * ld, 0);
    std::bernoulli_distribution keep(0.7);
    for (auto& b : p.dense) b = keep(rng) ? 1 : 0;
    if (nq > 2)
      for (int64_t j = 0; j < p.nk; ++j) p.dense[2 * ld + j] = 0;  // one query sees nothing
    p.mask.dense = p.dense.data();
    p.mask.ld = ld;
  }
  if (mk == MaskKind::block_causal || mk == MaskKind::both) {
    p.mask.q_block = 10;
    p.mask.k_block = 16;
    p.mask.q_block_offset = -1;  // queries 0..9 see nothing
  }
  return p;
}

// softmax(scale·QKᵀ + mask)·V with explicit concatenated K/V and the full score matrix, in double.
std::vector<float> naive_attention(const Problem& p) {
  std::vector<float> out(p.nq * p.out_ld, 0.0f);
  std::vector<const float*> krow, vrow;
  for (size_t s = 0; s < p.segs.size(); ++s)
    for (int64_t t = 0; t < p.segs[s].tokens; ++t) {
      krow.push_back(p.kf[s].data() + t * p.kv_ld);
      vrow.push_back(p.vf[s].data() + t * p.kv_ld);
    }
  const double scale = 1.0 / std::sqrt(static_cast<double>(p.d));
  for (int h = 0; h < p.heads; ++h) {
    std::vector<double> sc(p.nq * p.nk);
    for (int64_t i = 0; i < p.nq; ++i)
      for (int64_t j = 0; j < p.nk; ++j) {
        double s = 0;
        for (int c = 0; c < p.d; ++c) s += double(p.q[i * p.q_ld + h * p.d + c]) * krow[j][h * p.d + c];
        bool vis = true;
        if (p.use_mask && p.mask.dense) vis = p.mask.dense[i * p.mask.ld + j] != 0;
        if (p.use_mask && p.mask.q_block > 0)
          vis = vis && (j / p.mask.k_block <= i / p.mask.q_block + p.mask.q_block_offset);
        sc[i * p.nk + j] = vis ? s * scale : -std::numeric_limits<double>::infinity();
      }
    for (int64_t i = 0; i < p.nq; ++i) {
      double mx = -std::numeric_limits<double>::infinity();
      for (int64_t j = 0; j < p.nk; ++j) mx = std::max(mx, sc[i * p.nk + j]);
      if (std::isinf(mx)) continue;  // no visible key: zeros
      double sum = 0;
      for (int64_t j = 0; j < p.nk; ++j) sum += std::exp(sc[i * p.nk + j] - mx);
      for (int c = 0; c < p.d; ++c) {
        double acc = 0;
        for (int64_t j = 0; j < p.nk; ++j)
          acc += std::exp(sc[i * p.nk + j] - mx) / sum * vrow[j][h * p.d + c];
        out[i * p.out_ld + h * p.d + c] = static_cast<float>(acc);
      }
    }
  }
  return out;
}

double worst(const std::vector<float>& got, const std::vector<float>& ref, double atol, double rtol) {
  double w = 0;
  for (size_t i = 0; i < got.size(); ++i) {
    if (std::isnan(got[i])) return 1e30;
    w = std::max(w, std::fabs(double(got[i]) - ref[i]) / (atol + rtol * std::fabs(double(ref[i]))));
  }
  return w;
}

const float kSentinel = 12345.0f;  // out padding must keep it

// The runnable variants of the registry with products of one kind (fp32: all but the opt-in bf16_dot ones
// and the int16 q8 ones).
std::vector<const sk::AttentionVariant*> runnable_variants(sk::AttnDot dot) {
  std::vector<const sk::AttentionVariant*> out;
  for (const sk::AttentionVariant& v : sk::attention_variants())
    if (sk::runnable(v.info) && v.dot == dot) out.push_back(&v);
  return out;
}

}  // namespace

TEST_CASE("attention_reference matches a naive double softmax(QK^T)V") {
  std::mt19937 rng(31);
  for (MaskKind mk : {MaskKind::none, MaskKind::dense, MaskKind::block_causal, MaskKind::both}) {
    for (sk::KvType type : {sk::KvType::f32, sk::KvType::bf16, sk::KvType::q8}) {
      CAPTURE(mask_name(mk));
      CAPTURE(int(type));
      const Problem p = make_problem(23, {7, 0, 29}, 2, 16, type, mk, rng);
      std::vector<float> out(p.nq * p.out_ld, 0.0f);
      sk::attention_reference(p.args(out.data()));
      CHECK(worst(out, naive_attention(p), kRefTol, 0) <= 1.0);
    }
  }
}

TEST_CASE("attention: every variant against attention_reference") {
  std::mt19937 rng(32);
  const std::vector<std::vector<int64_t>> seg_sets = {{1}, {37}, {200}, {5, 0, 131}, {64, 64, 1}, {0}};
  for (int d : {64, 128, 32, 96, 256, 40}) {  // 40: reference fallback
    for (MaskKind mk : {MaskKind::none, MaskKind::dense, MaskKind::block_causal, MaskKind::both}) {
      SUBCASE((std::string("d=") + std::to_string(d) + " mask=" + mask_name(mk)).c_str()) {
        for (sk::KvType type : {sk::KvType::f32, sk::KvType::bf16, sk::KvType::q8}) {
          // q8 K/V (the gather's dequantisation, the same at every head size) at the model's 64, 128 and the
          // reference fallback only: the CI budget (this case also runs under qemu).
          if (type == sk::KvType::q8 && d != 64 && d != 128 && d != 40) continue;
          for (const auto& segs : seg_sets) {
            for (int64_t nq : {1, 17, 70, 300}) {
              if (nq == 300 && segs.size() != 3) continue;  // crosses the 256-query task boundary
              const int heads = nq == 17 ? 3 : 1;
              const Problem p = make_problem(nq, segs, heads, d, type, mk, rng);
              std::vector<float> ref(p.nq * p.out_ld, kSentinel);
              sk::attention_reference(p.args(ref.data()));
              for (const sk::AttentionVariant* v : runnable_variants(sk::AttnDot::f32)) {
                CAPTURE(v->info.name);
                CAPTURE(int(type));
                CAPTURE(nq);
                CAPTURE(p.nk);
                CAPTURE(segs.size());
                CAPTURE(heads);
                sk::ScopedVariant force(v->info.name);
                std::vector<float> got(p.nq * p.out_ld, kSentinel);
                sk::attention(p.args(got.data()), 1);
                CHECK(worst(got, ref, kAttnTolAbs, kAttnTolRel) <= 1.0);
              }
            }
          }
        }
      }
    }
  }
}

TEST_CASE("attention: results do not depend on the thread count") {
  std::mt19937 rng(33);
  for (sk::KvType type : {sk::KvType::f32, sk::KvType::bf16, sk::KvType::q8}) {
    const Problem p = make_problem(300, {100, 0, 333}, 4, 64, type, MaskKind::block_causal, rng);
    for (const sk::AttentionVariant& v : sk::attention_variants()) {
      const bool other_type =
          (v.dot == sk::AttnDot::bf16 && type != sk::KvType::bf16) ||
          ((v.dot == sk::AttnDot::i16 || v.dot == sk::AttnDot::i8) && type != sk::KvType::q8);
      if (!sk::runnable(v.info) || other_type) continue;
      CAPTURE(v.info.name);
      sk::ScopedVariant force(v.info.name);
      std::vector<float> a(p.nq * p.out_ld, 0.0f), b(p.nq * p.out_ld, 0.0f);
      sk::AttentionArgs a1 = p.args(a.data()), a2 = p.args(b.data());
      a1.bf16_dot = a2.bf16_dot = v.dot == sk::AttnDot::bf16;
      sk::attention(a1, 1);
      sk::attention(a2, 2);
      CHECK(std::memcmp(a.data(), b.data(), a.size() * 4) == 0);
    }
  }
}

namespace {

// A bf16_dot call on a CPU without a bf16-dot variant (e.g. the emulated Cortex-A53 / A76) is an fp32 call.
void check_bf16_dot_not_taken() {
  CHECK_FALSE(sk::bf16_native());
  std::mt19937 rng(35);
  const Problem p = make_problem(70, {5, 0, 131}, 2, 64, sk::KvType::bf16, MaskKind::both, rng);
  std::vector<float> ref(p.nq * p.out_ld, kSentinel), got(p.nq * p.out_ld, kSentinel);
  sk::attention_reference(p.args(ref.data()));
  sk::AttentionArgs a = p.args(got.data());
  a.bf16_dot = true;
  sk::attention(a, 1);
  CHECK(worst(got, ref, kAttnTolAbs, kAttnTolRel) <= 1.0);
}

}  // namespace

TEST_CASE("attention: every bf16_dot variant against attention_reference") {
  if (runnable_variants(sk::AttnDot::bf16).empty()) {
    std::printf(
        "SKIP: no bf16_dot variant runnable (no AVX512-BF16 / FEAT_BF16); checked that it is not taken\n");
    check_bf16_dot_not_taken();
    return;
  }
  // With bf16-representable Q the only rounding left is the probabilities' (2^-9 relative each, weights that
  // sum to 1, normalised by the fp32 sum): |Δout| <= 2^-9·max|V| + fp32 error; bound 2^-8·max|V|. With
  // arbitrary Q the scores also carry Q's rounding: a loose sanity bound.
  constexpr double kBf16DotTolAbs = 1e-2;
  CHECK(sk::bf16_native());
  std::mt19937 rng(34);
  for (const sk::AttentionVariant* v : runnable_variants(sk::AttnDot::bf16)) {
    sk::ScopedVariant force(v->info.name);
    for (int d : {64, 128}) {
      for (MaskKind mk : {MaskKind::none, MaskKind::both}) {
        for (bool exact_q : {true, false}) {
          CAPTURE(v->info.name);
          CAPTURE(d);
          CAPTURE(mask_name(mk));
          CAPTURE(exact_q);
          Problem p = make_problem(300, {5, 0, 131}, 2, d, sk::KvType::bf16, mk, rng);
          if (exact_q)
            for (auto& x : p.q) x = from_bf16(to_bf16(x));
          std::vector<float> ref(p.nq * p.out_ld, kSentinel), got(p.nq * p.out_ld, kSentinel);
          sk::attention_reference(p.args(ref.data()));
          sk::AttentionArgs a = p.args(got.data());
          a.bf16_dot = true;
          sk::attention(a, 2);
          MESSAGE(std::string(v->info.name)
                  << " d=" << d << " mask=" << std::string(mask_name(mk)) << (exact_q ? " bf16 Q" : " fp32 Q")
                  << ": max|d| " << worst(got, ref, 1.0, 0));
          if (exact_q) {
            double vmax = 0;
            for (const auto& seg : p.vf)
              for (float x : seg) vmax = std::max(vmax, double(std::fabs(x)));
            CHECK(worst(got, ref, std::ldexp(vmax, -8), 0) <= 1.0);
            CHECK(worst(got, ref, kAttnTolAbs, kAttnTolRel) > 1.0);  // P was rounded: the bf16 PV ran
          } else {
            CHECK(worst(got, ref, kBf16DotTolAbs, 0) <= 1.0);
            CHECK(worst(got, ref, 1e-7, 0) > 1.0);  // Q was rounded: proves the bf16_dot path ran
          }
        }
      }
    }
  }
}

namespace {

double max_abs(const std::vector<float>& x) {
  double m = 0;
  for (float v : x) m = std::max(m, double(std::fabs(v)));
  return m;
}

// The int16-dot bound of attention_i16dot_avx2.cpp for problem p: Q's rounding moves a score by at most
// δ = scale·D·max|q|·max|k|/65534 (an output by (e^{2δ} − 1)·max|V|), the probabilities' by at most
// BK·max|V|/65534 with BK <= 96 keys per block; plus the fp32 tolerance of the other variants.
double i16_dot_tolerance(const Problem& p) {
  double kmax = 0, vmax = 0;
  for (const auto& seg : p.kf) kmax = std::max(kmax, max_abs(seg));
  for (const auto& seg : p.vf) vmax = std::max(vmax, max_abs(seg));
  const double delta = p.d * max_abs(p.q) * kmax / 65534.0 / std::sqrt(double(p.d));
  return std::expm1(2 * delta) * vmax + 96.0 * vmax / 65534.0 + kAttnTolAbs;
}

}  // namespace

TEST_CASE("attention: every int16-dot q8 variant against attention_reference") {
  const auto variants = runnable_variants(sk::AttnDot::i16);
  if (variants.empty()) {
    std::printf("SKIP: no int16-dot q8 attention variant runnable (AVX2 only)\n");
    return;
  }
  std::mt19937 rng(36);
  for (const sk::AttentionVariant* v : variants) {
    sk::ScopedVariant force(v->info.name);
    for (int d : {32, 64, 96, 128, 256}) {
      double worst_abs = 0;
      for (MaskKind mk : {MaskKind::none, MaskKind::both}) {
        for (const std::vector<int64_t>& segs : {std::vector<int64_t>{5, 0, 131}, std::vector<int64_t>{37}}) {
          CAPTURE(v->info.name);
          CAPTURE(d);
          CAPTURE(mask_name(mk));
          CAPTURE(segs.size());
          const Problem p = make_problem(segs.size() == 3 ? 70 : 17, segs, 2, d, sk::KvType::q8, mk, rng);
          std::vector<float> ref(p.nq * p.out_ld, kSentinel), got(p.nq * p.out_ld, kSentinel);
          sk::attention_reference(p.args(ref.data()));
          const sk::AttentionArgs a = p.args(got.data());
          REQUIRE(v->accepts(a));  // forced and accepting: this variant runs the call
          sk::attention(a, 1);
          CHECK(worst(got, ref, i16_dot_tolerance(p), 0) <= 1.0);
          worst_abs = std::max(worst_abs, worst(got, ref, 1.0, 0));
        }
      }
      MESSAGE(std::string(v->info.name) << " d=" << d << ": max|d| " << worst_abs);
    }
  }
}

namespace {

// The int8-dot bound of attention_i8dot_neondot.cpp, per query of problem p: Q's rounding moves a score by at
// most δ = scale·max|q|·max_j Σ_d |k_jd| / 254 (0 when Q is int8-representable, `exact_q`), an output by
// (e^{2δ} − 1)·max|V|; the probabilities' rounding a block b of n_b visible keys by n_b·max_{j in b}
// p_j·max|V| / (510·l), with p and l those of the kernel's (perturbed) scores, within e^{2δ} of the exact
// ones computed here; plus the fp32 tolerance of the other variants. Blocks are the kernel's: bk keys from
// key 0.
std::vector<double> i8_dot_tolerance(const Problem& p, int h, int bk, bool exact_q) {
  double kl1 = 0, vmax = 0;
  for (size_t s = 0; s < p.segs.size(); ++s)
    for (int64_t t = 0; t < p.segs[s].tokens; ++t) {
      double l1 = 0;
      for (int c = 0; c < p.d; ++c) {
        l1 += std::fabs(p.kf[s][t * p.kv_ld + h * p.d + c]);
        vmax = std::max(vmax, double(std::fabs(p.vf[s][t * p.kv_ld + h * p.d + c])));
      }
      kl1 = std::max(kl1, l1);
    }
  std::vector<const float*> krow;
  for (size_t s = 0; s < p.segs.size(); ++s)
    for (int64_t t = 0; t < p.segs[s].tokens; ++t) krow.push_back(p.kf[s].data() + t * p.kv_ld + h * p.d);
  const double scale = 1.0 / std::sqrt(double(p.d));
  std::vector<double> tol(p.nq, kAttnTolAbs), sc(p.nk);
  for (int64_t i = 0; i < p.nq; ++i) {
    const float* q = p.q.data() + i * p.q_ld + h * p.d;
    double qmax = 0, mx = -std::numeric_limits<double>::infinity();
    for (int c = 0; c < p.d; ++c) qmax = std::max(qmax, double(std::fabs(q[c])));
    for (int64_t j = 0; j < p.nk; ++j) {
      double s = 0;
      for (int c = 0; c < p.d; ++c) s += double(q[c]) * krow[j][c];
      bool vis = true;
      if (p.use_mask && p.mask.dense) vis = p.mask.dense[i * p.mask.ld + j] != 0;
      if (p.use_mask && p.mask.q_block > 0)
        vis = vis && (j / p.mask.k_block <= i / p.mask.q_block + p.mask.q_block_offset);
      sc[j] = vis ? s * scale : -std::numeric_limits<double>::infinity();
      mx = std::max(mx, sc[j]);
    }
    if (std::isinf(mx)) continue;  // no visible key: zeros
    double l = 0, blocks = 0;
    for (int64_t j = 0; j < p.nk; ++j) l += std::exp(sc[j] - mx);
    for (int64_t b0 = 0; b0 < p.nk; b0 += bk) {
      double pmax = 0;
      int n = 0;
      for (int64_t j = b0; j < std::min<int64_t>(p.nk, b0 + bk); ++j)
        if (!std::isinf(sc[j])) {
          pmax = std::max(pmax, std::exp(sc[j] - mx));
          ++n;
        }
      blocks += n * pmax;
    }
    const double e2d = exact_q ? 1.0 : std::exp(2 * scale * qmax * kl1 / 254.0);
    tol[i] += (e2d - 1) * vmax + e2d * blocks / (510.0 * l) * vmax;
  }
  return tol;
}

// The kernels' key block at head_dim d (FlashShape::BK, kernels/attention/attention_impl.h).
int flash_block_keys(int d) {
  return d <= 64 ? 96 : d <= 128 ? 48 : 24;
}

}  // namespace

TEST_CASE("attention: every int8-dot q8 variant against attention_reference") {
  const auto variants = runnable_variants(sk::AttnDot::i8);
  std::mt19937 rng(37);
  if (variants.empty()) {  // e.g. Cortex-A53 (no FEAT_DotProd), Zen 3 (no VNNI): a q8 call takes another path
    const Problem p = make_problem(17, {37}, 2, 64, sk::KvType::q8, MaskKind::none, rng);
    std::vector<float> out(p.nq * p.out_ld, kSentinel);
    const sk::AttentionArgs a = p.args(out.data());
    const sk::AttentionVariant* v = sk::select_variant(
        sk::attention_variants(), [&](const sk::AttentionVariant& c) { return c.accepts(a); });
    REQUIRE(v);
    std::printf(
        "SKIP: no int8-dot q8 attention variant runnable (FEAT_DotProd, AVX512-VNNI or AVX-VNNI only); q8 "
        "runs %s\n",
        v->info.name);
    CHECK(v->dot != sk::AttnDot::i8);
    return;
  }
  for (const sk::AttentionVariant* v : variants) {
    sk::ScopedVariant force(v->info.name);
    for (int d : {32, 64, 96, 128, 256}) {
      double worst_abs[2] = {0, 0}, i16_pv = 0;
      for (bool exact_q : {true, false}) {
        for (MaskKind mk : {MaskKind::none, MaskKind::both}) {
          for (const std::vector<int64_t>& segs :
               {std::vector<int64_t>{5, 0, 131}, std::vector<int64_t>{37}}) {
            CAPTURE(v->info.name);
            CAPTURE(d);
            CAPTURE(exact_q);
            CAPTURE(mask_name(mk));
            CAPTURE(segs.size());
            Problem p = make_problem(segs.size() == 3 ? 70 : 17, segs, 2, d, sk::KvType::q8, mk, rng);
            if (exact_q)  // rows of 2^-6 times int8 with a ±127 in each head: quantize_q8 keeps them exactly
              for (int64_t i = 0; i < p.nq; ++i)
                for (int h = 0; h < p.heads; ++h) {
                  float* q = p.q.data() + i * p.q_ld + h * d;
                  for (int c = 0; c < d; ++c) q[c] = std::ldexp(std::nearbyint(q[c] * 63.5f), -6);
                  q[int(i + h) % d] = std::ldexp(i % 2 ? 127.f : -127.f, -6);
                }
            std::vector<float> ref(p.nq * p.out_ld, kSentinel), got(p.nq * p.out_ld, kSentinel);
            sk::attention_reference(p.args(ref.data()));
            const sk::AttentionArgs a = p.args(got.data());
            REQUIRE(v->accepts(a));  // forced and accepting: this variant runs the call
            sk::attention(a, 1);
            double w = 0;
            for (int h = 0; h < p.heads; ++h) {
              const std::vector<double> tol = i8_dot_tolerance(p, h, flash_block_keys(d), exact_q);
              for (int64_t i = 0; i < p.nq; ++i)
                for (int c = 0; c < d; ++c) {
                  const int64_t at = i * p.out_ld + h * d + c;
                  const double e = std::fabs(double(got[at]) - ref[at]);
                  CHECK(e <= tol[i]);
                  w = std::max(w, e);
                }
            }
            for (int64_t at = p.heads * d; at < p.nq * p.out_ld; at += p.out_ld)
              CHECK(got[at] == kSentinel);  // row padding untouched
            worst_abs[exact_q] = std::max(worst_abs[exact_q], w);
            double vmax = 0;
            for (const auto& seg : p.vf) vmax = std::max(vmax, max_abs(seg));
            i16_pv = std::max(i16_pv, 96.0 * vmax / 65534.0 + kAttnTolAbs);
          }
        }
      }
      // P was rounded to bytes: beyond the bound of int16 probabilities (i16_dot_tolerance's PV term), so the
      // int8 PV ran, not another variant's.
      CHECK(worst_abs[1] > i16_pv);
      MESSAGE(std::string(v->info.name)
              << " d=" << d << ": max|d| " << worst_abs[1] << " (int8 Q), " << worst_abs[0] << " (fp32 Q)");
    }
  }
}
