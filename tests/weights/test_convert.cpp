// Conversion of the golden checkpoints: .pt and .safetensors give byte-identical .surew files whose every
// value equals the source; sigma-head merge; bf16 rounding; torch >= 2.1 layout, "model" wrapper, strided
// tensors.
#include <doctest/doctest.h>

#include <cmath>
#include <map>

#include "runtime/format/weights_file.h"
#include "tests/weights/weights_test_util.h"
#include "weights_tools/checkpoint.h"
#include "weights_tools/convert.h"

using namespace sure;

namespace {

wt::ConvertOptions tiny_opts() {
  wt::ConvertOptions o;
  o.arch_json_path = test::tiny_arch_json();
  return o;
}

Status convert(const std::string& in, const std::string& out, const wt::ConvertOptions& o) {
  return wt::convert_checkpoint(in, out, o);
}

// Every tensor of the file equals the safetensors source bit for bit (names prefixed as given).
void check_equal_to_source(const WeightsFile& w, const std::string& src, const std::string& prefix) {
  wt::Checkpoint c;
  REQUIRE(wt::read_checkpoint(src, &c).ok());
  for (const auto& t : c.tensors) {
    CAPTURE(t.name);
    const TensorView* v = w.find(prefix + t.name);
    REQUIRE(v);
    CHECK(v->dtype == DType::f32);
    CHECK(v->shape == t.shape);
    CHECK(reinterpret_cast<uintptr_t>(v->data) % 64 == 0);
    CHECK(std::memcmp(v->data, t.data, static_cast<size_t>(t.numel()) * 4) == 0);
  }
}

}  // namespace

TEST_CASE("golden weights.pt and weights.safetensors convert to identical .surew files") {
  if (!test::have_shared("golden/lingbot-tiny-a/weights.pt")) return;
  const auto dir = test::fresh_dir("weights_convert");
  const std::string a = (dir / "pt.surew").string(), b = (dir / "st.surew").string();
  REQUIRE(convert(test::golden("weights.pt"), a, tiny_opts()).ok());
  REQUIRE(convert(test::golden("weights.safetensors"), b, tiny_opts()).ok());
  const std::string ba = test::read_bytes(a), bb = test::read_bytes(b);
  REQUIRE(ba.size() > 27'000'000);
  CHECK(ba == bb);
  CHECK(test::count_files(dir) == 2);  // no temporary files left

  WeightsFile w;
  const Status s = WeightsFile::open(a, &w);
  REQUIRE_MESSAGE(s.ok(), s.message());
  CHECK(w.tensors().size() == 386);
  CHECK(w.arch().selected_layers == std::vector<int>{1, 3, 4, 5});
  CHECK(w.arch().depth == 6);
  CHECK(w.find("aggregator.frame_blocks.0.attn.qkv.weight")->shape == std::vector<int64_t>{384, 128});
  CHECK(w.find("nonexistent") == nullptr);
  check_equal_to_source(w, test::golden("weights.safetensors"), "");

  const auto v = to_f32(*w.find("camera_head.pose_branch.fc2.bias"));
  REQUIRE(v.size() == 9);
  float ref[9];
  wt::Checkpoint c;
  REQUIRE(wt::read_checkpoint(test::golden("weights.safetensors"), &c).ok());
  for (const auto& t : c.tensors)
    if (t.name == "camera_head.pose_branch.fc2.bias") std::memcpy(ref, t.data, sizeof(ref));
  for (int i = 0; i < 9; ++i) CHECK(v[i] == ref[i]);
}

TEST_CASE("sigma head merge from .pt (dict under 'sigma_head') and .safetensors") {
  if (!test::have_shared("golden/lingbot-tiny-a/sigma_head/weights.pt")) return;
  const auto dir = test::fresh_dir("weights_merge");
  const std::string a = (dir / "pt.surew").string(), b = (dir / "st.surew").string();
  auto o = tiny_opts();
  o.merge_path = test::golden("sigma_head/weights.pt");
  Status s = convert(test::golden("weights.pt"), a, o);
  REQUIRE_MESSAGE(s.ok(), s.message());
  o.merge_path = test::golden("sigma_head/weights.safetensors");
  REQUIRE(convert(test::golden("weights.safetensors"), b, o).ok());
  CHECK(test::read_bytes(a) == test::read_bytes(b));
  WeightsFile w;
  REQUIRE(WeightsFile::open(a, &w).ok());
  CHECK(w.tensors().size() == 386 + 71);
  CHECK(w.arch().sigma_head.present);
  CHECK(w.arch().sigma_head.num_heads == 8);
  check_equal_to_source(w, test::golden("sigma_head/weights.safetensors"), "sigma_head.");
  check_equal_to_source(w, test::golden("weights.safetensors"), "");
}

TEST_CASE("bf16 conversion: weights rounded to nearest even, the rest exact") {
  if (!test::have_shared("golden/lingbot-tiny-a/weights.safetensors")) return;
  const auto dir = test::fresh_dir("weights_bf16");
  const std::string a = (dir / "bf16.surew").string();
  auto o = tiny_opts();
  o.dtype = DType::bf16;
  REQUIRE(convert(test::golden("weights.safetensors"), a, o).ok());
  WeightsFile w;
  REQUIRE(WeightsFile::open(a, &w).ok());
  wt::Checkpoint c;
  REQUIRE(wt::read_checkpoint(test::golden("weights.safetensors"), &c).ok());
  size_t n_bf16 = 0;
  for (const auto& t : c.tensors) {
    CAPTURE(t.name);
    const TensorView* v = w.find(t.name);
    REQUIRE(v);
    const bool matrix =
        t.shape.size() >= 2 && t.name.size() > 6 && t.name.substr(t.name.size() - 6) == "weight";
    CHECK(v->dtype == (matrix ? DType::bf16 : DType::f32));
    const auto got = to_f32(*v);
    const auto* src = reinterpret_cast<const float*>(t.data);
    for (size_t i = 0; i < got.size(); ++i) {
      if (!matrix) {
        CHECK(got[i] == src[i]);
        continue;
      }
      ++n_bf16;
      // Independent RNE reference: the nearer of the two bf16 neighbours, ties to the even mantissa.
      uint32_t u;
      std::memcpy(&u, &src[i], 4);
      const uint32_t lo = u & 0xFFFF0000u, hi = lo + 0x10000u;
      float flo, fhi;
      std::memcpy(&flo, &lo, 4);
      std::memcpy(&fhi, &hi, 4);
      const double dlo = std::fabs(double(src[i]) - flo), dhi = std::fabs(double(fhi) - src[i]);
      const float want = dlo < dhi ? flo : dhi < dlo ? fhi : (((lo >> 16) & 1) ? fhi : flo);
      if (got[i] != want) {
        CHECK(got[i] == want);
        break;
      }
    }
  }
  CHECK(n_bf16 > 6'000'000);
}

TEST_CASE(
    "torch >= 2.1 layout, {'model': ...} wrapper with extra entries, torch 1.13 layout all give the same "
    "file") {
  if (!test::have_shared("golden/lingbot-tiny-a/weights.pt")) return;
  const auto dir = test::fresh_dir("weights_layouts");
  const auto items = test::unzip(test::read_bytes(test::golden("weights.pt")));
  REQUIRE(items.size() == 388);
  // Rename weights/ → archive/, add byteorder, .data/serialization_id and the version records torch 2 writes,
  // and wrap the state dict as a training script saves it: {'step': 7, 'model': state_dict, 'config': {...},
  // 'args': argparse.Namespace, 'optimizer': Adam's state_dict() (int64 step tensors), 'best': a NumPy
  // float64, 'rng_state': a uint8 tensor}. None of it but the model is read; no global is ever called.
  std::vector<test::ZipItem> v2;
  for (auto it : items) {
    it.name = "archive/" + it.name.substr(it.name.find('/') + 1);
    if (it.name == "archive/data.pkl") {
      REQUIRE(it.data.substr(0, 2) == "\x80\x02");
      REQUIRE(it.data.back() == '.');
      const std::string args = "}" + test::pk::str("lr") + "G\x3f\xb9\x99\x99\x99\x99\x99\x9a" + "s" +
                               test::pk::str("flags") + "](\x88\x89Ne" + "s" + test::pk::str("name") +
                               "\x8c\x03"
                               "abc" +
                               "s" + test::pk::str("n") + "K\x05" + "s";  // SETITEM per entry
      const std::string lr = "G\x3f\x1a\x36\xe2\xeb\x1c\x43\x2d";         // 1e-4
      const std::string ns = "cargparse\nNamespace\n)\x81}(" + test::pk::str("lr") + lr +
                             test::pk::str("epochs") + "K\x05" +
                             "ub";  // NEWOBJ, then BUILD with its __dict__
      const std::string optimizer =
          "}(" + test::pk::str("state") + "}" + test::pk::integer(0) + "}(" + test::pk::str("step") +
          test::pk::tensor("x1", 1, 0, {}, {}, "LongStorage") + test::pk::str("exp_avg") +
          test::pk::tensor("x2", 4, 0, {4}, {1}) + "us" + test::pk::str("param_groups") + "]}(" +
          test::pk::str("lr") + lr + test::pk::str("betas") + "G\x3f\xec\xcc\xcc\xcc\xcc\xcc\xcd" +
          "G\x3f\xef\xf7\xce\xd9\x16\x87\x2b\x86" + test::pk::str("params") + "]" + test::pk::integer(0) +
          "a" + "ua" + "u";
      const std::string f8 = "cnumpy.core.multiarray\nscalar\ncnumpy\ndtype\n(" + test::pk::str("f8") +
                             "\x89\x88tR(K\x03" + test::pk::str("<") +
                             "NNNJ\xff\xff\xff\xffJ\xff\xff\xff\xff" + test::pk::integer(0) + "tb" + "C\x08" +
                             std::string(8, '\x01') + "\x86R";
      it.data = std::string("\x80\x02}(") + test::pk::str("step") + std::string("J\x07\x00\x00\x00", 5) +
                test::pk::str("model") + it.data.substr(2, it.data.size() - 3) + test::pk::str("config") +
                args + test::pk::str("args") + ns + test::pk::str("optimizer") + optimizer +
                test::pk::str("best") + f8 + test::pk::str("rng_state") +
                test::pk::tensor("x3", 16, 0, {16}, {1}, "ByteStorage") + "u.";
    }
    v2.push_back(it);
  }
  v2.insert(v2.begin() + 1, {"archive/byteorder", "little", 0});
  v2.push_back({"archive/data/x1", std::string(8, '\0'), 0});
  v2.push_back({"archive/data/x2", test::float_bytes({0, 0, 0, 0}), 0});
  v2.push_back({"archive/data/x3", std::string(16, '\x07'), 0});
  v2.push_back({"archive/.data/serialization_id", "1234567890", 0});
  v2.push_back({"archive/.data/version", "3\n", 0});
  const std::string in = (dir / "v2.pt").string(), out2 = (dir / "v2.surew").string(),
                    out1 = (dir / "v1.surew").string();
  test::write_bytes(in, test::make_zip(v2));
  const Status s = convert(in, out2, tiny_opts());
  REQUIRE_MESSAGE(s.ok(), s.message());
  REQUIRE(convert(test::golden("weights.pt"), out1, tiny_opts()).ok());
  CHECK(test::read_bytes(out1) == test::read_bytes(out2));

  // byteorder "big" is refused.
  for (auto& it : v2)
    if (it.name == "archive/byteorder") it.data = "big";
  test::write_bytes(in, test::make_zip(v2));
  const std::string out3 = (dir / "big.surew").string();
  const Status sb = convert(in, out3, tiny_opts());
  CHECK(!sb.ok());
  CHECK(sb.message().find("byteorder") != std::string::npos);
  CHECK(!std::filesystem::exists(out3));
}

TEST_CASE("zip64 archives (as written for checkpoints over 4 GB) convert like the original") {
  if (!test::have_shared("golden/lingbot-tiny-a/weights.pt")) return;
  const auto dir = test::fresh_dir("weights_zip64");
  const std::string in = (dir / "z64.pt").string(), out64 = (dir / "z64.surew").string(),
                    out = (dir / "ref.surew").string();
  test::write_bytes(in, test::make_zip(test::unzip(test::read_bytes(test::golden("weights.pt"))), true));
  const Status s = convert(in, out64, tiny_opts());
  REQUIRE_MESSAGE(s.ok(), s.message());
  REQUIRE(convert(test::golden("weights.pt"), out, tiny_opts()).ok());
  CHECK(test::read_bytes(out) == test::read_bytes(out64));
}

TEST_CASE("strided, offset and half-precision storages are rebuilt contiguously") {
  // storage 0: 12 floats 0..11; t = storage[2:].view(...) with size (2, 3) and stride (1, 2) (a transpose).
  std::vector<float> s0(12);
  for (int i = 0; i < 12; ++i) s0[i] = float(i);
  const uint16_t h[4] = {0x3C00, 0xC000, 0x0001, 0x7BFF};  // f16: 1, -2, 2^-24, 65504
  const uint16_t b[2] = {0x3F80, 0x4049};                  // bf16: 1, 3.140625
  const std::string pkl = test::pk::state_dict({
      {"t", test::pk::tensor("0", 12, 2, {2, 3}, {1, 2})},
      {"c", test::pk::tensor("0", 12, 0, {3}, {1})},
      {"h", test::pk::tensor("1", 4, 0, {2, 2}, {2, 1}, "HalfStorage")},
      {"b", test::pk::tensor("2", 2, 0, {2}, {1}, "BFloat16Storage")},
      {"z", test::pk::tensor("0", 12, 0, {0, 5}, {5, 1})},
  });
  const std::string zip = test::make_zip({{"m/data.pkl", pkl, 0},
                                          {"m/data/0", test::float_bytes(s0), 0},
                                          {"m/data/1", std::string(reinterpret_cast<const char*>(h), 8), 0},
                                          {"m/data/2", std::string(reinterpret_cast<const char*>(b), 4), 0},
                                          {"m/version", "3\n", 0}});
  std::vector<wt::SourceTensor> ts;
  const Status s = wt::read_torch_zip(reinterpret_cast<const uint8_t*>(zip.data()), zip.size(), &ts);
  REQUIRE_MESSAGE(s.ok(), s.message());
  REQUIRE(ts.size() == 5);
  std::map<std::string, const wt::SourceTensor*> m;
  for (const auto& t : ts) m[t.name] = &t;
  float t[6];
  wt::gather(*m["t"], t);
  const float want[6] = {2, 4, 6, 3, 5, 7};  // element (i, j) = storage[2 + i + 2j]
  for (int i = 0; i < 6; ++i) CHECK(t[i] == want[i]);
  CHECK(!m["t"]->contiguous());
  CHECK(m["c"]->contiguous());
  CHECK(m["h"]->dtype == DType::f16);
  uint16_t hh[4];
  wt::gather(*m["h"], hh);
  float hf[4];
  convert_to_f32(DType::f16, hh, 4, hf);
  CHECK(hf[0] == 1.0f);
  CHECK(hf[1] == -2.0f);
  CHECK(hf[2] == std::ldexp(1.0f, -24));
  CHECK(hf[3] == 65504.0f);
  uint16_t bb[2];
  wt::gather(*m["b"], bb);
  CHECK(bf16_to_f32(bb[1]) == 3.140625f);
  CHECK(m["z"]->numel() == 0);
}

TEST_CASE("dtype conversions") {
  CHECK(f32_to_bf16(1.0f) == 0x3F80);
  CHECK(f32_to_bf16(f32_from_bits(0x3F808000u)) == 0x3F80);  // tie → even
  CHECK(f32_to_bf16(f32_from_bits(0x3F818000u)) == 0x3F82);  // tie → even (up)
  CHECK(f32_to_bf16(f32_from_bits(0x3F808001u)) == 0x3F81);
  CHECK(std::isnan(bf16_to_f32(f32_to_bf16(NAN))));
  CHECK(f32_to_bf16(f32_from_bits(0x7F7FFFFFu)) == 0x7F80);  // max float rounds to inf
  // f16 round trip of every finite half value.
  for (uint32_t h = 0; h < 0x10000; ++h) {
    if ((h & 0x7C00) == 0x7C00) continue;
    const float f = f16_to_f32(static_cast<uint16_t>(h));
    if (f32_to_f16(f) != h) {
      CHECK(f32_to_f16(f) == h);
      break;
    }
  }
  CHECK(f32_to_f16(65520.0f) == 0x7C00);
  CHECK(f32_to_f16(65519.0f) == 0x7BFF);
  CHECK(f32_to_f16(std::ldexp(1.0f, -25)) == 0x0000);  // tie → even (0)
  CHECK(f32_to_f16(std::ldexp(1.5f, -25)) == 0x0001);
  CHECK(f32_to_f16(std::ldexp(3.0f, -25)) == 0x0002);  // 1.5 ulp tie → even (2)
}
