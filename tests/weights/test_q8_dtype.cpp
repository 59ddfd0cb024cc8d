// The q8 dtype of .surew (code 3): the blob layout (int8 plane with rows padded to blocks of 32, then the
// fp32 scales), the tools' choice of which tensors are q8, the values against an independent check of the
// block rounding, and the parser's refusals.
#include <doctest/doctest.h>

#include <cmath>

#include "runtime/format/surew_format.h"
#include "runtime/format/weights_file.h"
#include "tests/weights/small_arch.h"
#include "tests/weights/weights_test_util.h"
#include "weights_tools/convert.h"
#include "weights_tools/random_weights.h"
#include "weights_tools/surew_writer.h"

using namespace sure;

namespace {

std::string tmp(const std::string& name) {
  return (test::tmp_dir("weights_q8") / name).string();
}

// Independent of the quantiser's code: one block of a q8 blob reproduces x (n values) within half a step,
// its scale is max|x| / 127, the largest value maps to ±127, the padding is zero.
void check_block(const float* x, int n, const int8_t* q, float s) {
  float amax = 0;
  int at = 0;
  for (int i = 0; i < n; ++i)
    if (std::fabs(x[i]) > amax) amax = std::fabs(x[i]), at = i;
  CHECK(s == amax / 127.f);
  for (int i = 0; i < n; ++i) {
    CHECK(q[i] >= -127);
    CHECK(std::fabs(double(q[i]) * s - x[i]) <= 0.5 * s * (1 + 1e-5));
  }
  if (amax > 0) CHECK(std::abs(int(q[at])) == 127);
  for (int i = n; i < 32; ++i) CHECK(q[i] == 0);
}

// Every block of the q8 tensor t against the fp32 values x; to_f32 gives q · s.
void check_q8_tensor(const TensorView& t, const std::vector<float>& x) {
  CAPTURE(t.name);
  const Q8Layout l = q8_layout(t.shape);
  REQUIRE(l.rows * l.cols == int64_t(x.size()));
  CHECK(t.nbytes() == l.rows * l.blocks * 36);
  const auto* plane = static_cast<const int8_t*>(t.data);
  const auto* scales = reinterpret_cast<const float*>(plane + l.plane_bytes());
  const std::vector<float> deq = to_f32(t);
  size_t wrong = 0;
  for (int64_t r = 0; r < l.rows; ++r)
    for (int64_t b = 0; b < l.blocks; ++b) {
      const int n = int(std::min<int64_t>(32, l.cols - 32 * b));
      const float s = scales[r * l.blocks + b];
      const int8_t* q = plane + r * l.row_stride() + 32 * b;
      check_block(&x[r * l.cols + 32 * b], n, q, s);
      for (int i = 0; i < n; ++i) wrong += deq[r * l.cols + 32 * b + i] != float(q[i]) * s;
    }
  CHECK(wrong == 0);
}

}  // namespace

TEST_CASE(
    "q8 dtype: surew random --dtype q8 is the f32 file with DINO's and the aggregator's linears q8 (first "
    "blocks bf16)") {
  const std::string fp = tmp("r-f32.surew"), qp = tmp("r-q8.surew");
  REQUIRE(wt::write_random(test::small_arch(), fp, DType::f32, 9).ok());
  REQUIRE(wt::write_random(test::small_arch(), qp, DType::q8, 9).ok());
  WeightsFile f, q;
  REQUIRE(WeightsFile::open(fp, &f).ok());
  const Status st = WeightsFile::open(qp, &q);
  REQUIRE_MESSAGE(st.ok(), st.message());
  CHECK(q.verify_data().ok());
  int counts[4] = {};
  for (const TensorSpec& spec : expected_tensors(test::small_arch())) {
    CAPTURE(spec.name);
    const TensorView* a = f.find(spec.name);
    const TensorView* b = q.find(spec.name);
    REQUIRE((a && b));
    const bool first_block =
        spec.name.find("blocks.0.") != std::string::npos;  // kept bf16 (docs/precision.md)
    const bool agg_linear =
        spec.role == TensorRole::linear && spec.name.rfind("aggregator.", 0) == 0 && !first_block;
    const bool camera_mlp = spec.role == TensorRole::linear &&
                            spec.name.rfind("camera_head.trunk.", 0) == 0 &&
                            spec.name.find(".mlp.") != std::string::npos;
    // The sigma head fp32; every other weight (the rest of the camera head too) bf16 when not q8.
    const bool f32_kept = spec.name.rfind("sigma_head.", 0) == 0 || spec.role == TensorRole::param;
    const DType want = agg_linear || camera_mlp ? DType::q8 : f32_kept ? DType::f32 : DType::bf16;
    CHECK(b->dtype == want);
    CHECK(wt::stored_dtype(spec, DType::q8) == want);
    CHECK(weight_dtype(spec, Precision::q8) == want);  // the rule --precision q8 packs by
    ++counts[int(b->dtype)];
    const std::vector<float> x = to_f32(*a);
    if (b->dtype == DType::q8) {
      check_q8_tensor(*b, x);
    } else if (b->dtype == DType::bf16) {
      const auto* h = static_cast<const uint16_t*>(b->data);
      size_t wrong = 0;
      for (size_t i = 0; i < x.size(); ++i) wrong += h[i] != f32_to_bf16(x[i]);
      CHECK(wrong == 0);
    } else {
      CHECK(std::memcmp(a->data, b->data, size_t(a->nbytes())) == 0);
    }
  }
  // small_arch: 1 DINO block and 2 × 4 aggregator blocks, 4 linears each; the first of each kind bf16; one
  // camera-head trunk block's fc1 and fc2.
  CHECK(counts[int(DType::q8)] == 4 * (2 * 3) + 2);
  CHECK(counts[int(DType::bf16)] > 0);
  CHECK(q.file_bytes() < f.file_bytes());
}

// The one precision rule (weight_dtype) in the other modes: fp32 keeps everything f32; bf16 narrows DINO's
// and the aggregator's weights (the patch embedding too) and the depth head's convolutions, never the camera
// head, the sigma head or a param. q8 mode narrows the camera head's trunk MLPs to q8 and its other weights
// to bf16 (docs/precision.md); its params stay f32.
TEST_CASE(
    "precision rule: fp32 all f32; bf16 for DINO, the aggregator and the depth head; q8 camera head bf16 "
    "but its trunk MLPs") {
  int bf16 = 0;
  for (const TensorSpec& spec : expected_tensors(test::small_arch())) {
    CAPTURE(spec.name);
    CHECK(weight_dtype(spec, Precision::fp32) == DType::f32);
    const bool weight = spec.role != TensorRole::param;
    const bool narrow =
        weight && (spec.name.rfind("aggregator.", 0) == 0 || spec.name.rfind("depth_head.", 0) == 0);
    CHECK(weight_dtype(spec, Precision::bf16) == (narrow ? DType::bf16 : DType::f32));
    if (!weight) CHECK(weight_dtype(spec, Precision::q8) == DType::f32);
    if (weight && spec.name.rfind("camera_head.", 0) == 0) {
      const bool mlp =
          spec.name.rfind("camera_head.trunk.", 0) == 0 && spec.name.find(".mlp.") != std::string::npos;
      CHECK(weight_dtype(spec, Precision::q8) == (mlp ? DType::q8 : DType::bf16));
    }
    bf16 += weight_dtype(spec, Precision::bf16) == DType::bf16;
  }
  CHECK(bf16 > 0);
  for (Precision p : {Precision::bf16, Precision::q8}) {
    CHECK(weight_dtype({"sigma_head.decoder.0.weight", {8, 8, 3, 3}, TensorRole::conv}, p) == DType::f32);
    CHECK(weight_dtype({"sigma_head.cross_attn.cross_attn.in_proj_weight", {6, 2}, TensorRole::linear}, p) ==
          DType::f32);
  }
}

TEST_CASE("q8 dtype: any tensor of rank >= 2, rows padded to blocks of 32 (the patch embedding's 588)") {
  const auto specs = expected_tensors(test::small_arch());
  std::vector<wt::SurewEntry> entries;
  for (const auto& s : specs)
    entries.push_back({s.name, s.shape.size() >= 2 ? DType::q8 : DType::f32, s.shape});
  const std::string p = tmp("all-q8.surew");
  std::vector<std::vector<float>> values;
  wt::SurewWriter w;
  REQUIRE(w.begin(p, test::small_arch(), entries).ok());
  uint64_t state = 77;
  for (const auto& e : entries) {
    std::vector<float> x(size_t(numel(e.shape)));
    for (float& v : x) {
      state = state * 6364136223846793005ull + 1442695040888963407ull;
      v = float(int64_t(state >> 40) - (int64_t(1) << 23)) / float(1 << 20);  // [-8, 8)
    }
    if (!x.empty() && x.size() % 5 == 0)
      std::fill(x.begin(), x.begin() + std::min<size_t>(40, x.size()), 0.f);
    if (e.dtype == DType::q8)
      REQUIRE(w.write_q8(x.data(), e.shape).ok());
    else
      REQUIRE(w.write(x.data(), x.size() * 4).ok());
    values.push_back(std::move(x));
  }
  REQUIRE(w.finish().ok());
  WeightsFile q;
  const Status st = WeightsFile::open(p, &q);
  REQUIRE_MESSAGE(st.ok(), st.message());
  CHECK(q.verify_data().ok());
  bool padded = false;
  for (size_t i = 0; i < entries.size(); ++i) {
    const TensorView& t = q.tensors()[i];
    if (t.dtype != DType::q8) continue;
    padded |= q8_layout(t.shape).cols % 32 != 0;
    check_q8_tensor(t, values[i]);
  }
  CHECK(padded);
  CHECK(q8_layout({64, 3, 14, 14}).cols == 588);
  CHECK(q8_layout({64, 3, 14, 14}).blocks == 19);
  CHECK(tensor_nbytes(DType::q8, {64, 3, 14, 14}) == 64 * 19 * 36);
}

TEST_CASE("q8 dtype: the parser refuses wrong sizes and ranks, the writer refuses rank < 2") {
  const std::string p = tmp("base-q8.surew");
  REQUIRE(wt::write_random(test::small_arch(), p, DType::q8, 2).ok());
  const std::string good = test::read_bytes(p);
  // Table entry positions (the layout of docs/weights-format.md).
  struct Entry {
    std::string name;
    size_t dtype, nbytes;
    int ndim;
  };
  std::vector<Entry> table;
  uint64_t pos;
  std::memcpy(&pos, good.data() + surew::kOffTableOffset, 8);
  uint32_t count;
  std::memcpy(&count, good.data() + surew::kOffTensorCount, 4);
  for (uint32_t i = 0; i < count; ++i) {
    uint16_t n;
    std::memcpy(&n, good.data() + pos, 2);
    Entry e{good.substr(pos + 2, n), pos + 2 + n, 0, good[pos + 3 + n]};
    e.nbytes = e.dtype + 2 + 8 * e.ndim + 8;
    table.push_back(e);
    pos = e.nbytes + 8 + 4;
  }
  const auto find = [&](const std::string& name) {
    for (const Entry& e : table)
      if (e.name == name) return e;
    FAIL("no entry " << name);
    return table[0];
  };
  const auto expect = [&](const std::string& bytes, const std::string& needle) {
    test::write_bytes(tmp("mutated.surew"), bytes);
    WeightsFile w;
    const Status s = WeightsFile::open(tmp("mutated.surew"), &w);
    REQUIRE(!s.ok());
    CAPTURE(s.message());
    CHECK(s.message().find(needle) != std::string::npos);
    CHECK(s.message().find('\n') == std::string::npos);
  };
  {
    const Entry e = find("aggregator.frame_blocks.1.attn.qkv.weight");  // [192, 64] q8: 192 · 2 · 36 bytes
    CHECK(good[e.dtype] == 3);
    std::string b = good;
    uint64_t nb;
    std::memcpy(&nb, b.data() + e.nbytes, 8);
    CHECK(nb == 192 * 2 * 36);
    nb -= 4;  // the last scale missing
    std::memcpy(b.data() + e.nbytes, &nb, 8);
    expect(b, "aggregator.frame_blocks.1.attn.qkv.weight: 13820 data bytes for 12288 q8 elements (13824");
  }
  {
    std::string b = good;
    b[find("aggregator.frame_blocks.0.attn.qkv.bias").dtype] = 3;
    expect(b, "aggregator.frame_blocks.0.attn.qkv.bias: q8 needs rank >= 2, not 1");
  }
  {
    std::string b = good;  // f32 [1, 2, 1, 64]: 512 bytes, but as q8 one row of 128 values is 144
    b[find("aggregator.camera_token").dtype] = 3;
    expect(b, "aggregator.camera_token: 512 data bytes for 128 q8 elements (144 expected)");
  }
  wt::SurewWriter w;
  const Status s = w.begin(tmp("rank1.surew"), test::small_arch(), {{"x", DType::q8, {32}}});
  CHECK(!s.ok());
  CHECK(s.message().find("q8 needs rank >= 2") != std::string::npos);
}
