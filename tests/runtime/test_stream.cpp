// End-to-end streaming parity on lingbot-tiny-a (n, k, N from its config.json: eviction, trajectory specials
// and non-keyframes all occur): pose_enc, c2w, intrinsics, depth and confidence of every frame against the
// official model, at every ISA level the host runs and at 1 and 2 threads (bit-identical across thread
// counts); the bf16 deviation is reported against a looser tolerance.
#include <doctest/doctest.h>
#include <malloc.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>

#include "kernels/attention/attention_kernels.h"
#include "kernels/cpu.h"
#include "tests/runtime/golden_tiny.h"

namespace sure::test {
namespace {

constexpr double kOutputTol = 1e-4;  // max|Δ| / max|ref|: pose_enc, c2w, intrinsics, depth, depth_conf (fp32)
constexpr double kBf16Tol = 5e-2;    // the same measure for the bf16 mode (official bf16 noise is ~1e-2)

struct Errors {
  double pose, c2w, K, depth, conf;
};

Errors stream_errors(const std::vector<FrameOutput>& out) {
  const auto& E = tiny_case().expected;
  Errors e;
  e.pose = rel_max_err(gather(out, [](const FrameOutput& o) { return o.pose_enc; }), E.at("pose_enc").data);
  e.c2w = rel_max_err(gather(out, [](const FrameOutput& o) { return o.c2w; }), E.at("c2w").data);
  e.K = rel_max_err(gather(out, [](const FrameOutput& o) { return o.K; }), E.at("intrinsics").data);
  e.depth =
      rel_max_err(gather(out, [](const FrameOutput& o) -> const std::vector<float>& { return o.depth; }),
                  E.at("depth").data);
  e.conf =
      rel_max_err(gather(out, [](const FrameOutput& o) -> const std::vector<float>& { return o.depth_conf; }),
                  E.at("depth_conf").data);
  return e;
}

bool same_bits(const std::vector<FrameOutput>& a, const std::vector<FrameOutput>& b) {
  if (a.size() != b.size()) return false;
  for (size_t i = 0; i < a.size(); ++i) {
    if (std::memcmp(a[i].pose_enc.data(), b[i].pose_enc.data(), sizeof(float) * 9) != 0) return false;
    if (a[i].depth != b[i].depth || a[i].depth_conf != b[i].depth_conf) return false;
  }
  return true;
}

TEST_CASE("lingbot-tiny-a: streaming outputs match the official model at every ISA and thread count") {
  if (!have_shared(kTinyCase)) return;
  const TinyCase& c = tiny_case();
  REQUIRE_MESSAGE(c.error.empty(), c.error);
  const Model* m = tiny_model(Precision::fp32);
  REQUIRE(m);
  const kernels::Isa initial = kernels::active_isa();
  // For emulated CI runs (qemu), where one stream costs minutes: SURE_TEST_ACTIVE_ISA_ONLY=1 runs only the
  // level active at start (SURE_ISA); SURE_TEST_THREADS=T streams once, at T threads, against the official
  // outputs, without the 1-vs-2-thread bit comparison (run natively, and for every kernel under qemu).
  const bool only_active = std::getenv("SURE_TEST_ACTIVE_ISA_ONLY") != nullptr;
  const char* threads_env = std::getenv("SURE_TEST_THREADS");
  const int threads = threads_env ? std::atoi(threads_env) : 1;
  REQUIRE_MESSAGE(threads >= 1, "SURE_TEST_THREADS must be a positive integer");
  for (kernels::Isa isa :
       {kernels::Isa::scalar, kernels::Isa::avx2, kernels::Isa::avx512, kernels::Isa::neon}) {
    if (!kernels::isa_available(isa) || (only_active && isa != initial)) continue;
    REQUIRE(kernels::set_isa(isa));
    CAPTURE(std::string(kernels::isa_name(isa)));
    std::vector<FrameOutput> out1, out2;
    int64_t memory = 0;
    Status st = run_tiny_stream(*m, threads, false, &out1, &memory);
    REQUIRE_MESSAGE(st.ok(), st.message());
    REQUIRE(out1.size() == c.frames.size());
    const Errors e = stream_errors(out1);
    MESSAGE(std::string(kernels::isa_name(isa))
            << " at " << threads << " thread(s): pose_enc " << e.pose << ", c2w " << e.c2w << ", intrinsics "
            << e.K << ", depth " << e.depth << ", depth_conf " << e.conf
            << " (max|d|/max|ref|); session memory " << memory / 1e6 << " MB");
    CHECK(e.pose <= kOutputTol);
    CHECK(e.c2w <= kOutputTol);
    CHECK(e.K <= kOutputTol);
    CHECK(e.depth <= kOutputTol);
    CHECK(e.conf <= kOutputTol);
    // Per frame as well (a late-frame failure must not hide behind a large early maximum).
    for (size_t f = 0; f < out1.size(); ++f) {
      CAPTURE(f);
      const size_t hw = out1[f].depth.size();
      CHECK(rel_max_err(out1[f].pose_enc.data(), c.expected.at("pose_enc").data.data() + 9 * f, 9) <=
            kOutputTol);
      CHECK(rel_max_err(out1[f].depth.data(), c.expected.at("depth").data.data() + hw * f, hw) <= kOutputTol);
      CHECK(rel_max_err(out1[f].depth_conf.data(), c.expected.at("depth_conf").data.data() + hw * f, hw) <=
            kOutputTol);
    }
    if (threads_env) {
      std::printf("SKIP: SURE_TEST_THREADS=%d: the 1 and 2 thread outputs are not compared\n", threads);
      continue;
    }
    st = run_tiny_stream(*m, 2, false, &out2);
    REQUIRE_MESSAGE(st.ok(), st.message());
    CHECK_MESSAGE(same_bits(out1, out2), "1 and 2 threads differ");
  }
  kernels::set_isa(initial);
}

TEST_CASE("lingbot-tiny-a: bf16 mode (aggregator weights and KV cache in bf16, camera head fp32)") {
  if (!have_shared(kTinyCase)) return;
  const TinyCase& c = tiny_case();
  REQUIRE_MESSAGE(c.error.empty(), c.error);
  const Model* m = tiny_model(Precision::bf16);
  REQUIRE(m);
  std::vector<FrameOutput> out;
  const Status st = run_tiny_stream(*m, 2, false, &out);
  REQUIRE_MESSAGE(st.ok(), st.message());
  const Errors e = stream_errors(out);
  MESSAGE("bf16 vs official fp32: pose_enc " << e.pose << ", c2w " << e.c2w << ", intrinsics " << e.K
                                             << ", depth " << e.depth << ", depth_conf " << e.conf);
  CHECK(e.pose <= kBf16Tol);
  CHECK(e.depth <= kBf16Tol);
  CHECK(e.conf <= kBf16Tol);
  // bf16 must actually differ from fp32 (the mode is not silently fp32).
  CHECK(e.depth > 1e-6);
}

// The products of the attention variant that runs the tiny model's q8 K/V calls on this CPU (head_dim 64; the
// camera head's 128 takes the same one): fp32 tiles, AVX2's int16 or the int8 dot products (FEAT_DotProd,
// VNNI).
kernels::AttnDot q8_attention_dot() {
  kernels::AttentionArgs a;
  a.kv_type = kernels::KvType::q8;
  a.head_dim = 64;
  return kernels::select_variant(kernels::attention_variants(),
                                 [&](const kernels::AttentionVariant& v) { return v.accepts(a); })
      ->dot;
}

// The accuracy ladder: max|Δ|/max|ref| against the official fp32 outputs for fp32, bf16, q8 weights alone
// (the precision rule's q8 mode: int8 DINO and aggregator linear layers but their first blocks bf16, the rest
// as bf16, bf16 KV cache), the q8 KV cache alone (fp32 weights, int8 K/V with a scale per token and head) and
// both (--precision q8), and the sigma head's streamed log σ², printed for the record. The bounds are
// regression guards: the figures measured on x86 AVX2 (docs/precision.md) plus about 40 % (q8_0 rounding is about
// 1/254 of each block's largest value, on top of bf16's own noise; a broken scale or a lost block gives O(1),
// which this catches), and the 1e-2 target where it binds (pose_enc and depth; c2w misses it:
// docs/precision.md).
TEST_CASE("lingbot-tiny-a: accuracy of fp32, bf16, q8 weights, q8 KV and q8 (regression guard)") {
  if (!have_shared(kTinyCase)) return;
  const TinyCase& c = tiny_case();
  REQUIRE_MESSAGE(c.error.empty(), c.error);
  // With the sigma-head golden, the merged model (the head does not change the other outputs), so that its
  // log σ² error is measured in the same runs.
  const bool sigma = have_shared(std::string(kTinyCase) + "/sigma_head");
  if (sigma) REQUIRE_MESSAGE(sigma_case().error.empty(), sigma_case().error);
  struct Mode {
    const char* name;
    Precision p;
    std::optional<kernels::KvType> kv;
    Errors e{};
    double sigma = 0;
  };
  Mode modes[] = {{"fp32", Precision::fp32, {}},
                  {"bf16", Precision::bf16, {}},
                  {"q8 weights (bf16 KV)", Precision::q8, kernels::KvType::bf16},
                  {"q8 KV (fp32 weights)", Precision::fp32, kernels::KvType::q8},
                  {"q8 (weights and KV)", Precision::q8, {}}};
  for (Mode& m : modes) {
    const Model* model = sigma ? sigma_model(m.p) : tiny_model(m.p);
    REQUIRE(model);
    std::vector<FrameOutput> out;
    const Status st = run_tiny_stream(*model, 2, false, &out, nullptr, m.kv);
    REQUIRE_MESSAGE(st.ok(), st.message());
    const Errors e = m.e = stream_errors(out);
    if (sigma) m.sigma = sigma_stream_error(out);
    std::printf(
        "accuracy %s vs official fp32 (max|d|/max|ref|): pose_enc %.3g, c2w %.3g, depth %.3g, "
        "depth_conf %.3g, sigma log_var %.3g\n",
        m.name, e.pose, e.c2w, e.depth, e.conf, m.sigma);
  }
  // Measured (pose_enc / c2w / depth / depth_conf / sigma log_var; q8 mode's camera head bf16, its trunk MLPs
  // q8): q8 weights 7.01e-3 / 1.60e-2 / 7.55e-3 / 4.08e-3 / 9.31e-3; q8 KV (the camera head's cache q8 too)
  // 8.78e-4 / 1.98e-3 / 2.71e-4 / 1.33e-4 / 4.43e-4 with AVX2's int16-dot attention, 7.19e-4 / 1.66e-3 /
  // 2.67e-4 / 1.30e-4 / 4.49e-4 where attention dequantises to fp32 (AVX-512, NEON); both 6.69e-3 / 1.74e-2 /
  // 7.37e-3 / 4.93e-3 / 9.35e-3 (int16-dot), 8.86e-3 / 2.25e-2 / 8.25e-3 / 4.51e-3 / 9.00e-3 (fp32 tiles).
  // Each bound covers the larger of the two. The int8-dot attention (int8 Q, probabilities in 256 steps per
  // row and block: FEAT_DotProd, AVX512-VNNI, AVX-VNNI) is coarser: under qemu-aarch64 -cpu max (only the
  // last two modes) q8 KV 2.42e-3 / 4.79e-3 / 9.27e-4 / 5.70e-4 / 1.56e-3, its own bounds below, both
  // 7.35e-3 / 1.96e-2 / 8.29e-3 / 4.60e-3 / 9.18e-3; on AMD EPYC Zen 5 (attention_i8dot__avx512vnni) q8 KV
  // 1.95e-3 / 3.87e-3 / 9.36e-4 / 5.62e-4 / 1.58e-3, both 8.57e-3 / 2.32e-2 / 8.87e-3 / 4.31e-3 / 1.06e-2;
  // all within the bounds.
  const Mode &w = modes[2], &kv = modes[3], &q = modes[4];
  CHECK(w.e.pose <= 9.8e-3);
  CHECK(w.e.c2w <= 2.2e-2);
  CHECK(w.e.depth <= 1e-2);  // the target (+40 % would be 1.06e-2)
  CHECK(w.e.conf <= 5.7e-3);
  const bool i8 = q8_attention_dot() == kernels::AttnDot::i8;
  CHECK(kv.e.pose <= (i8 ? 3.4e-3 : 1.23e-3));
  CHECK(kv.e.c2w <= (i8 ? 6.7e-3 : 2.8e-3));
  CHECK(kv.e.depth <= (i8 ? 1.3e-3 : 3.8e-4));
  CHECK(kv.e.conf <= (i8 ? 8e-4 : 1.9e-4));
  CHECK(q.e.pose <= 1e-2);  // the target (+40 %: 1.2e-2)
  CHECK(q.e.c2w <= 3.1e-2);
  CHECK(q.e.depth <= 1e-2);  // the target (+40 %: 1.16e-2)
  CHECK(q.e.conf <= 6.3e-3);
  if (sigma) {
    CHECK(w.sigma <= 1.3e-2);
    CHECK(kv.sigma <= (i8 ? 2.2e-3 : 6.3e-4));
    CHECK(q.sigma <= 1.26e-2);
    CHECK(q.sigma > modes[0].sigma);
  }
  // Really quantised (not silently fp32 or bf16).
  CHECK(w.e.depth > modes[0].e.depth);
  CHECK(kv.e.depth > modes[0].e.depth);
}

// The q8 dtype of the file (surew convert --dtype q8): the loader packs its blocks as stored, so a q8 file
// runs bit for bit as the fp32 file does under --precision q8 (one quantiser, kernels/gemm/q8_block.h).
TEST_CASE("lingbot-tiny-a: a q8 .surew runs bit for bit as the fp32 file under --precision q8") {
  if (!have_shared(kTinyCase)) return;
  const TinyCase& c = tiny_case();
  REQUIRE_MESSAGE(c.error.empty(), c.error);
  const std::string q8_path = (tmp_dir("runtime-net") / "lingbot-tiny-a-q8.surew").string();
  Status st = convert_golden((c.dir / "weights.pt").string(), c.model_config, q8_path, "", 0, DType::q8);
  REQUIRE_MESSAGE(st.ok(), st.message());
  std::unique_ptr<Model> q8_file;
  st = Model::open(q8_path, Precision::q8, &q8_file);
  REQUIRE_MESSAGE(st.ok(), st.message());
  const Model* fp32_file = tiny_model(Precision::q8);
  REQUIRE(fp32_file);
  MESSAGE("file bytes: q8 " << q8_file->file_bytes() << ", fp32 " << fp32_file->file_bytes());
  CHECK(q8_file->file_bytes() < fp32_file->file_bytes());
  CHECK(q8_file->packed_bytes() == fp32_file->packed_bytes());
  std::vector<FrameOutput> a, b;
  st = run_tiny_stream(*q8_file, 2, false, &a);
  REQUIRE_MESSAGE(st.ok(), st.message());
  st = run_tiny_stream(*fp32_file, 1, false, &b);
  REQUIRE_MESSAGE(st.ok(), st.message());
  CHECK_MESSAGE(same_bits(a, b), "the q8 file and the fp32 file under --precision q8 differ");
}

TEST_CASE("lingbot-tiny-a + sigma head: frame t gets head(t-1, t), frame 0 the median of frame 1's map") {
  if (!have_shared(std::string(kTinyCase) + "/sigma_head")) return;
  const SigmaCase& sc = sigma_case();
  REQUIRE_MESSAGE(sc.error.empty(), sc.error);
  REQUIRE(sc.model->sigma_head());
  std::vector<FrameOutput> out;
  const Status st = run_tiny_stream(*sc.model, 2, false, &out);
  REQUIRE_MESSAGE(st.ok(), st.message());
  REQUIRE(out.size() == tiny_case().frames.size());
  for (const FrameOutput& f : out) REQUIRE(f.sigma_logvar.size() == 2 * f.depth.size());
  for (size_t p = 0; p < sc.pairs.size(); ++p) {
    const int t = sc.pairs[p].second;
    REQUIRE(sc.pairs[p].first == t - 1);
    const double e =
        rel_max_err(out[t].sigma_logvar, sc.expected.at("pair" + std::to_string(p) + ".log_var").data);
    MESSAGE("sigma log_var frame " << t << " (pair " << p << "): " << e << " (max|d|/max|ref|)");
    CHECK(e <= kOutputTol);
  }
  // Frame 0: per channel, the (lower) median of frame 1's map, computed here independently by sorting.
  const size_t hw = out[1].depth.size();
  for (int ch = 0; ch < 2; ++ch) {
    std::vector<float> v(out[1].sigma_logvar.begin() + ch * hw, out[1].sigma_logvar.begin() + (ch + 1) * hw);
    std::sort(v.begin(), v.end());
    const float median = v[(hw - 1) / 2];
    for (size_t i = 0; i < hw; i += 97) CHECK(out[0].sigma_logvar[ch * hw + i] == median);
  }
  // The head does not change the network's other outputs.
  const double pose = rel_max_err(gather(out, [](const FrameOutput& o) { return o.pose_enc; }),
                                  tiny_case().expected.at("pose_enc").data);
  CHECK(pose <= kOutputTol);
}

TEST_CASE("session: bad sizes and options are clear errors") {
  if (!have_shared(kTinyCase)) return;
  const TinyCase& c = tiny_case();
  REQUIRE_MESSAGE(c.error.empty(), c.error);
  const Model* m = tiny_model(Precision::fp32);
  REQUIRE(m);
  std::unique_ptr<StreamingSession> s;
  SessionOptions o;
  CHECK(!StreamingSession::create(*m, 100, 224, o, &s).ok());  // not a multiple of 14
  o.window = 0;
  CHECK(!StreamingSession::create(*m, 168, 224, o, &s).ok());
  o.window = 3;
  o.precision = Precision::bf16;
  CHECK(!StreamingSession::create(*m, 168, 224, o, &s).ok());  // model opened fp32
  o.precision = Precision::fp32;
  REQUIRE(StreamingSession::create(*m, 168, 224, o, &s).ok());
  ImageU8 small;
  small.width = 112;
  small.height = 84;
  small.rgb.assign(112 * 84 * 3, 0);
  std::vector<FrameOutput> out;
  const Status st = s->push(small, &out);
  CHECK(!st.ok());
  MESSAGE(st.message());
}

// The resident set of this process (/proc/self/statm), 0 where there is no /proc.
int64_t resident_bytes() {
  long pages = 0, resident = 0;
  FILE* f = std::fopen("/proc/self/statm", "r");
  if (!f) return 0;
  if (std::fscanf(f, "%ld %ld", &pages, &resident) != 2) resident = 0;
  std::fclose(f);
  return static_cast<int64_t>(resident) * sysconf(_SC_PAGESIZE);
}

TEST_CASE("session: a resident session holds its memory from create() to the end, with the same outputs") {
  if (!have_shared(kTinyCase)) return;
  const TinyCase& c = tiny_case();
  REQUIRE_MESSAGE(c.error.empty(), c.error);
  const Model* m = tiny_model(Precision::fp32);
  REQUIRE(m);
  const int H = c.frames[0].height, W = c.frames[0].width;
  // Blocks of 1 MiB and more as fresh mappings (not memory an earlier test freed and left resident), so
  // that the resident set measures what create() wrote.
  mallopt(M_MMAP_THRESHOLD, 1 << 20);
  std::vector<FrameOutput> out[2];
  for (int resident = 0; resident < 2; ++resident) {
    SessionOptions o = tiny_session_options(2);
    o.resident = resident == 1;
    const int64_t before = resident_bytes();
    std::unique_ptr<StreamingSession> s;
    REQUIRE(StreamingSession::create(*m, H, W, o, &s).ok());
    const int64_t grown = resident_bytes() - before;
    const SessionMemory mem = s->memory();
    const int64_t caches = mem.kv_cache + mem.camera_cache;
    CAPTURE(resident);
    CAPTURE(grown);
    CAPTURE(caches);
    if (before > 0) {
      // Resident: every page of both caches is written at create(); lazy: they are only reserved. (A
      // block the heap already held resident may serve a small part: hence 90 %.)
      if (o.resident)
        CHECK(grown >= caches * 9 / 10);
      else
        CHECK(grown < caches / 4);
    }
    const int64_t reserved = s->memory_bytes();
    for (const ImageU8& f : c.frames) REQUIRE(s->push(f, &out[resident]).ok());
    REQUIRE(s->finish(&out[resident]).ok());
    // Resident: the phase-1 buffers stay, what create() reserved is what the session holds to the end.
    if (o.resident)
      CHECK(s->memory_bytes() == reserved);
    else
      CHECK(s->memory_bytes() < reserved);
  }
  CHECK(same_bits(out[0], out[1]));
}

TEST_CASE("session: memory is bounded by (n + k) frames, the trajectory specials and the camera cache") {
  if (!have_shared(kTinyCase)) return;
  const TinyCase& c = tiny_case();
  REQUIRE_MESSAGE(c.error.empty(), c.error);
  const Model* m = tiny_model(Precision::fp32);
  REQUIRE(m);
  SessionOptions o;
  o.scale_frames = 2;
  o.window = 2;
  o.threads = 2;
  // A small resolution (the top-left 112×84 of each golden frame) keeps 300 frames quick.
  constexpr int kW = 112, kH = 84;
  std::vector<ImageU8> crops(c.frames.size());
  for (size_t f = 0; f < c.frames.size(); ++f) {
    crops[f].width = kW;
    crops[f].height = kH;
    for (int y = 0; y < kH; ++y)
      crops[f].rgb.insert(crops[f].rgb.end(), c.frames[f].pixel(0, y), c.frames[f].pixel(0, y) + 3 * kW);
  }
  std::unique_ptr<StreamingSession> s;
  REQUIRE(StreamingSession::create(*m, kH, kW, o, &s).ok());
  const int64_t reserved = s->memory_bytes();
  const Arch& mc = m->arch();
  const int64_t P = mc.special_tokens() + (kH / mc.patch_size) * (kW / mc.patch_size);
  const int64_t frame_kv = 2 * static_cast<int64_t>(mc.depth) * P * mc.embed_dim * 4;
  const int64_t special_kv = 2 * static_cast<int64_t>(mc.depth) * mc.special_tokens() * mc.embed_dim * 4;
  // The KV reserve: n + k frame slots per layer, one transient slot (a non-keyframe) for all layers, and the
  // trajectory specials of max_frames − n − k + 1 frames.
  const int64_t transient = 2 * P * mc.embed_dim * 4;
  CHECK(s->kv_cache_bytes() == (o.scale_frames + o.window) * frame_kv + transient +
                                   (o.max_frames - o.scale_frames - o.window + 1) * special_kv);
  int64_t streaming = 0;  // memory_bytes() once phase 1 ran: the step buffers cut to one frame
  const int64_t camera = 2 * static_cast<int64_t>(mc.camera_head.iterations) * mc.camera_head.trunk_depth *
                         mc.camera_head.dim * 4;
  std::vector<FrameOutput> out;
  constexpr int kFrames = 300;  // the issue asks for at least 300 frames at a small resolution
  for (int i = 0; i < kFrames; ++i) {
    REQUIRE(s->push(crops[i % crops.size()], &out).ok());
    if (i + 1 == o.scale_frames) {
      streaming = s->memory_bytes();
      CHECK(streaming < reserved);
    }
    // Nothing is allocated after create(); the phase-1 step buffers are freed after phase 1.
    CHECK(s->memory_bytes() == (i + 1 < o.scale_frames ? reserved : streaming));
    const int cached = i + 1 < o.scale_frames ? 0 : i + 1;  // phase-1 frames are buffered until the n-th
    const int64_t evicted = std::max(0, cached - o.scale_frames - o.window);
    const int64_t expected_in_use = std::min<int64_t>(cached, o.scale_frames + o.window) * frame_kv +
                                    evicted * special_kv + cached * camera;
    CHECK(s->kv_cache_bytes_in_use() == expected_in_use);
  }
  CHECK(out.size() == kFrames);
}

}  // namespace
}  // namespace sure::test
