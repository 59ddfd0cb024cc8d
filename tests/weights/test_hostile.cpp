// Truncated, corrupted and hostile checkpoints: each gives a clear error naming the problem, and no output
// file (not even a temporary one) is left behind.
#include <doctest/doctest.h>

#include <functional>

#include "tests/weights/weights_test_util.h"
#include "weights_tools/convert.h"

using namespace sure;

namespace {

// Writes `bytes` as the input, converts, and checks the error message and that nothing was written.
void expect_refused(const std::string& label, const std::string& bytes, const std::string& needle,
                    const std::string& merge_bytes = "") {
  CAPTURE(label);
  const auto dir = test::fresh_dir("weights_hostile");
  const std::string in = (dir / "in.bin").string(), out = (dir / "out.surew").string();
  test::write_bytes(in, bytes);
  wt::ConvertOptions o;
  o.arch_json_path = test::tiny_arch_json();
  size_t inputs = 1;
  if (!merge_bytes.empty()) {
    o.merge_path = (dir / "merge.bin").string();
    test::write_bytes(o.merge_path, merge_bytes);
    ++inputs;
  }
  const Status s = wt::convert_checkpoint(in, out, o);
  REQUIRE(!s.ok());
  CAPTURE(s.message());
  CHECK(s.message().find(needle) != std::string::npos);
  CHECK(s.message().find('\n') == std::string::npos);  // one line
  CHECK(!std::filesystem::exists(out));
  CHECK(test::count_files(dir) == inputs);
}

std::string golden_pt() {
  return test::read_bytes(test::golden("weights.pt"));
}
std::string golden_st() {
  return test::read_bytes(test::golden("weights.safetensors"));
}

// The golden .pt with its data.pkl (or another entry) replaced.
std::string pt_with(const std::string& entry, const std::function<std::string(std::string)>& edit,
                    bool drop = false) {
  std::vector<test::ZipItem> out;
  for (auto it : test::unzip(golden_pt())) {
    if (it.name == entry) {
      if (drop) continue;
      it.data = edit(it.data);
    }
    out.push_back(it);
  }
  return test::make_zip(out);
}

std::string small_zip(const std::string& pkl, int64_t floats = 4) {
  return test::make_zip(
      {{"m/data.pkl", pkl, 0},
       {"m/data/0", test::float_bytes(std::vector<float>(static_cast<size_t>(floats), 1.0f)), 0}});
}

// The golden safetensors with an edit of its JSON header (data offsets are relative to the data section, so
// the header may change length).
std::string st_with(const std::string& from, const std::string& to) {
  const std::string b = golden_st();
  uint64_t n;
  std::memcpy(&n, b.data(), 8);
  std::string header = b.substr(8, n);
  const size_t p = header.find(from);
  REQUIRE(p != std::string::npos);
  header.replace(p, from.size(), to);
  std::string out;
  test::put_le<uint64_t>(&out, header.size());
  return out + header + b.substr(8 + n);
}

}  // namespace

TEST_CASE("hostile pickles") {
  if (!test::have_shared("golden/lingbot-tiny-a/weights.pt")) return;
  const std::string pkl = "weights/data.pkl";
  expect_refused("os.system via GLOBAL",
                 pt_with(pkl,
                         [](std::string p) {
                           return test::replace_once(p, "ccollections\nOrderedDict\n", "cos\nsystem\n");
                         }),
                 "os.system(...), never called");
  expect_refused("builtins.eval via STACK_GLOBAL",
                 small_zip("\x80\x02" + test::pk::str("builtins") + test::pk::str("eval") + "\x93" + "(" +
                           test::pk::str("1") + "tR."),
                 "builtins.eval(...), never called");
  expect_refused("INST opcode", pt_with(pkl, [](std::string p) { return p.insert(2, "i"); }),
                 "forbidden opcode 0x69");
  expect_refused("REDUCE on a storage class",
                 small_zip("\x80\x02"
                           "ctorch\nFloatStorage\n)R."),
                 "REDUCE on a storage class");
  expect_refused("truncated pickle", pt_with(pkl, [](std::string p) { return p.substr(0, p.size() / 2); }),
                 "pickle");
  expect_refused("non-tensor value", small_zip(test::pk::state_dict({{"a", "K\x05"}})),
                 "entry a is not a tensor");
  expect_refused("memo key never stored", small_zip("\x80\x02h\x07."), "memo key 7");
  expect_refused("stack underflow", small_zip("\x80\x02s."), "stack underflow");
  expect_refused(
      "huge dimension",
      small_zip(test::pk::state_dict({{"a", test::pk::tensor("0", 4, 0, {int64_t{1} << 62}, {1})}})),
      "out-of-range");
  expect_refused("overflowing shape product",
                 small_zip(test::pk::state_dict(
                     {{"a", test::pk::tensor("0", 4, 0, {int64_t{1} << 40, int64_t{1} << 40}, {0, 0})}})),
                 "too many elements");
  expect_refused("stride past the storage",
                 small_zip(test::pk::state_dict({{"a", test::pk::tensor("0", 4, 0, {2, 2}, {4, 1})}})),
                 "reach element 5 of a 4-element storage");
  expect_refused("storage numel larger than its bytes",
                 small_zip(test::pk::state_dict({{"a", test::pk::tensor("0", 5, 0, {5}, {1})}})),
                 "storage 0 holds 16 bytes");
  expect_refused("duplicate key",
                 small_zip(test::pk::state_dict({{"a", test::pk::tensor("0", 4, 0, {4}, {1})},
                                                 {"a", test::pk::tensor("0", 4, 0, {4}, {1})}})),
                 "duplicate key a");
  expect_refused(
      "double storage class",
      small_zip(test::pk::state_dict({{"a", test::pk::tensor("0", 4, 0, {4}, {1}, "DoubleStorage")}})),
      "entry a is a tensor of torch.DoubleStorage, not a float32/bf16/f16 tensor");
}

TEST_CASE("bad zip archives") {
  if (!test::have_shared("golden/lingbot-tiny-a/weights.pt")) return;
  expect_refused("garbage after PK signature", std::string("PK\x03\x04", 4) + std::string(300, 'x'),
                 "no end-of-central-directory");
  const std::string pt = golden_pt();
  expect_refused("truncated to half", pt.substr(0, pt.size() / 2), "bad zip archive");
  expect_refused("truncated by one byte", pt.substr(0, pt.size() - 1), "bad zip archive");
  {
    std::string b = pt;
    b[b.size() / 2] ^= 0x10;  // inside some tensor's data
    expect_refused("flipped data byte", b, "CRC-32 mismatch");
  }
  expect_refused("missing storage entry", pt_with("weights/data/5", nullptr, true), "storage 5 is missing");
  expect_refused("short storage entry",
                 pt_with("weights/data/0", [](std::string d) { return d.substr(0, d.size() - 4); }),
                 "storage 0 holds");
  {
    auto items = test::unzip(pt);
    for (auto& it : items)
      if (it.name == "weights/data/3") it.method = 8;
    expect_refused("deflate entry", test::make_zip(items), "compressed entries are not supported");
  }
  expect_refused("no data.pkl", pt_with("weights/data.pkl", nullptr, true), "no <name>/data.pkl");
  expect_refused("empty file", "", "unknown checkpoint format");
}

TEST_CASE("bad safetensors") {
  if (!test::have_shared("golden/lingbot-tiny-a/weights.safetensors")) return;
  const std::string st = golden_st();
  {
    std::string b = st;
    const uint64_t huge = uint64_t{1} << 40;
    std::memcpy(b.data(), &huge, 8);
    b[8] = '{';
    expect_refused("header length past the end", b, "header length");
  }
  expect_refused("truncated", st.substr(0, st.size() - 100), "outside the");
  expect_refused("unsupported dtype",
                 st_with(R"("dtype":"F32","shape":[512,128])", R"("dtype":"I64","shape":[512,128])"),
                 "dtype \"I64\" is not supported");
  expect_refused("shape/bytes mismatch",
                 st_with(R"("aggregator.frame_blocks.3.mlp.fc1.weight":{"dtype":"F32","shape":[512,128])",
                         R"("aggregator.frame_blocks.3.mlp.fc1.weight":{"dtype":"F32","shape":[512,127])"),
                 "data bytes for shape");
  expect_refused("overflowing shape",
                 st_with(R"("shape":[1,2,1,128],"data_offsets")",
                         R"("shape":[4294967296,4294967296,1,128],"data_offsets")"),
                 "overflowing shape");
  expect_refused("broken JSON", st_with(R"({"__metadata__":)", R"({"__metadata__" )"), "JSON");
}

TEST_CASE("architecture mismatches name the tensor") {
  if (!test::have_shared("golden/lingbot-tiny-a/weights.safetensors")) return;
  expect_refused(
      "missing tensor",
      st_with("\"aggregator.frame_blocks.3.mlp.fc2.bias\"", "\"aggregator.frame_blocks.3.mlp.fc2.biaz\""),
      "missing tensor aggregator.frame_blocks.3.mlp.fc2.bias");
  expect_refused("wrong shape",
                 st_with(R"("aggregator.frame_blocks.3.mlp.fc1.weight":{"dtype":"F32","shape":[512,128])",
                         R"("aggregator.frame_blocks.3.mlp.fc1.weight":{"dtype":"F32","shape":[128,512])"),
                 "tensor aggregator.frame_blocks.3.mlp.fc1.weight has shape [128, 512], the architecture "
                 "needs [512, 128]");
  if (!test::have_shared("golden/lingbot-tiny-a/sigma_head/weights.safetensors")) return;
  // A merge file that is a main checkpoint: its tensors become sigma_head.aggregator.* → unexpected.
  expect_refused("wrong merge file", golden_st(), "unexpected tensor sigma_head.aggregator", golden_st());
}
