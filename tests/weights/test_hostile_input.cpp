// Issue 16's crafted inputs against the format readers, each built here: declared sizes checked before
// allocation, parsers linear in their input, safetensors' byte ranges tiling the data exactly, NaN/Inf
// refused by the converter, and the .surew v2 checksums (a flipped bit is found; version 1 still opens, with
// a warning). Each case stays far below 200 MB and 2 s.
#include <doctest/doctest.h>

#include <chrono>
#include <cmath>
#include <limits>

#include "runtime/format/json.h"
#include "runtime/format/surew_format.h"
#include "runtime/format/weights_file.h"
#include "tests/weights/small_arch.h"
#include "tests/weights/weights_test_util.h"
#include "weights_tools/checkpoint.h"
#include "weights_tools/convert.h"
#include "weights_tools/random_weights.h"
#include "weights_tools/zip_reader.h"

using namespace sure;

namespace {

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

// A safetensors file from a header text and a data section.
std::string safetensors(const std::string& header, const std::string& data) {
  std::string out;
  test::put_le<uint64_t>(&out, header.size());
  return out + header + data;
}

std::string f32_entry(const std::string& name, int64_t n, int64_t begin) {
  return "\"" + name + "\":{\"dtype\":\"F32\",\"shape\":[" + std::to_string(n) + "],\"data_offsets\":[" +
         std::to_string(begin) + "," + std::to_string(begin + 4 * n) + "]}";
}

Status read_st(const std::string& bytes, std::vector<wt::SourceTensor>* ts) {
  return wt::read_safetensors(reinterpret_cast<const uint8_t*>(bytes.data()), bytes.size(), ts);
}

}  // namespace

TEST_CASE("JSON: 50 000 keys parse in linear time; a late duplicate is still found; values are bounded") {
  std::string big = "{";
  for (int i = 0; i < 50000; ++i) big += (i ? ",\"k" : "\"k") + std::to_string(i) + "\":" + std::to_string(i);
  const auto t0 = std::chrono::steady_clock::now();
  JsonValue v;
  REQUIRE(json_parse(big + "}", &v).ok());
  CHECK(seconds_since(t0) < 2.0);  // the linear duplicate scan took 13 s on such a header
  REQUIRE(v.find("k49999") != nullptr);
  CHECK(v.find("k49999")->as_int() == 49999);
  CHECK(v.find("k123")->as_int() == 123);
  CHECK(v.find("nope") == nullptr);
  const Status dup = json_parse(big + ",\"k7\":1}", &v);
  REQUIRE(!dup.ok());
  CHECK(dup.message().find("duplicate key \"k7\"") != std::string::npos);

  std::string arr = "[0";
  arr.reserve(2 * kJsonMaxValues + 16);
  for (int64_t i = 0; i < kJsonMaxValues; ++i) arr += ",0";
  const Status many = json_parse(arr + "]", &v);
  REQUIRE(!many.ok());
  CHECK(many.message().find("more than 524288 values") != std::string::npos);
}

TEST_CASE("safetensors: a header of 50 000 tensors is fast; overlaps, gaps, trailing bytes are refused") {
  std::string header = "{";
  for (int i = 0; i < 50000; ++i) header += (i ? "," : "") + f32_entry("t" + std::to_string(i), 1, 4 * i);
  header += "}";
  std::vector<wt::SourceTensor> ts;
  const auto t0 = std::chrono::steady_clock::now();
  const Status ok = read_st(safetensors(header, std::string(4 * 50000, '\0')), &ts);
  REQUIRE_MESSAGE(ok.ok(), ok.message());
  CHECK(ts.size() == 50000);
  CHECK(seconds_since(t0) < 2.0);

  const std::string data(32, '\0');
  const auto refused = [&](const std::string& h, const std::string& d, const std::string& needle) {
    const Status s = read_st(safetensors(h, d), &ts);
    REQUIRE(!s.ok());
    CAPTURE(s.message());
    CHECK(s.message().find(needle) != std::string::npos);
  };
  refused("{" + f32_entry("a", 4, 0) + "," + f32_entry("b", 4, 8) + "}", data.substr(0, 24), "overlap");
  refused("{" + f32_entry("a", 2, 0) + "," + f32_entry("b", 2, 16) + "}", data.substr(0, 24), "gap");
  refused("{" + f32_entry("a", 4, 0) + "," + f32_entry("b", 2, 16) + "}", data, "8 bytes after the last");
  CHECK(read_st(safetensors("{" + f32_entry("a", 4, 0) + "," + f32_entry("b", 4, 16) + "}", data), &ts).ok());
  // A header length beyond the limit is refused from the 8-byte prefix alone.
  std::string huge;
  test::put_le<uint64_t>(&huge, uint64_t{17} << 20);
  huge += "{" + std::string(1000, ' ');
  const Status h = read_st(huge, &ts);
  REQUIRE(!h.ok());
  CHECK(h.message().find("header length") != std::string::npos);
}

TEST_CASE("zip: 60 000 entries are found by name in linear time") {
  std::vector<test::ZipItem> items;
  for (int i = 0; i < 60000; ++i) items.push_back({"m/data/" + std::to_string(i), "abcd", 0});
  const std::string zip = test::make_zip(items);
  const auto t0 = std::chrono::steady_clock::now();
  wt::ZipArchive z;
  REQUIRE(wt::ZipArchive::open(reinterpret_cast<const uint8_t*>(zip.data()), zip.size(), &z).ok());
  int found = 0;
  for (int i = 0; i < 60000; ++i) found += z.find("m/data/" + std::to_string(i)) != nullptr;
  CHECK(found == 60000);
  CHECK(z.find("m/data/60000") == nullptr);
  CHECK(seconds_since(t0) < 2.0);  // the linear lookup per tensor took 19 s on such a .pt
}

TEST_CASE("torch: a shape whose element count wraps 128 bits ([2^32] x 4, stride 0) is refused") {
  const int64_t g = int64_t{1} << 32;
  const std::string pkl =
      test::pk::state_dict({{"a", test::pk::tensor("0", 4, 0, {g, g, g, g}, {0, 0, 0, 0})}});
  const std::string zip = test::make_zip({{"m/data.pkl", pkl, 0}, {"m/data/0", std::string(16, '\0'), 0}});
  std::vector<wt::SourceTensor> ts;
  const Status s = wt::read_checkpoint_memory(reinterpret_cast<const uint8_t*>(zip.data()), zip.size(), &ts);
  REQUIRE(!s.ok());
  CHECK(s.message().find("too many elements") != std::string::npos);
}

TEST_CASE("torch: a training checkpoint's state_dict entry is the state dict") {
  const std::string inner = test::pk::state_dict({{"w", test::pk::tensor("0", 4, 0, {4}, {1})}});
  // {"state_dict": OrderedDict(w=...)}: the inner pickle without its protocol header and STOP.
  const std::string pkl =
      "\x80\x02}" + test::pk::str("state_dict") + inner.substr(2, inner.size() - 3) + "s.";
  const std::string zip =
      test::make_zip({{"m/data.pkl", pkl, 0}, {"m/data/0", test::float_bytes({1, 2, 3, 4}), 0}});
  std::vector<wt::SourceTensor> ts;
  const Status s = wt::read_checkpoint_memory(reinterpret_cast<const uint8_t*>(zip.data()), zip.size(), &ts);
  REQUIRE_MESSAGE(s.ok(), s.message());
  REQUIRE(ts.size() == 1);
  CHECK(ts[0].name == "w");
}

TEST_CASE("convert: a NaN or Inf weight is refused, naming the tensor, and nothing is written") {
  if (!test::have_shared("golden/lingbot-tiny-a/weights.safetensors")) return;
  std::string st = test::read_bytes(test::golden("weights.safetensors"));
  uint64_t hlen;
  std::memcpy(&hlen, st.data(), 8);
  const float bad[2] = {std::numeric_limits<float>::quiet_NaN(), std::numeric_limits<float>::infinity()};
  for (float v : bad) {
    std::string b = st;
    std::memcpy(b.data() + 8 + hlen + 64, &v, 4);  // inside the first tensors
    const auto dir = test::fresh_dir("weights_nan");
    const std::string in = (dir / "in.safetensors").string(), out = (dir / "out.surew").string();
    test::write_bytes(in, b);
    wt::ConvertOptions o;
    o.arch_json_path = test::tiny_arch_json();
    wt::ConvertReport rep;
    const Status s = wt::convert_checkpoint(in, out, o, &rep);
    REQUIRE(!s.ok());
    CAPTURE(s.message());
    CHECK(s.message().find("is not finite") != std::string::npos);
    CHECK(s.message().find(in) != std::string::npos);
    CHECK(rep.input_fault);
    CHECK(test::count_files(dir) == 1);  // no OUT, no OUT.tmp
  }
}

TEST_CASE("convert --dtype bf16: a finite weight beyond bf16's range is refused, naming the tensor") {
  if (!test::have_shared("golden/lingbot-tiny-a/weights.safetensors")) return;
  std::string st = test::read_bytes(test::golden("weights.safetensors"));
  uint64_t hlen;
  std::memcpy(&hlen, st.data(), 8);
  // The first element of a linear layer's weight (stored in bf16; the largest finite float rounds to Inf).
  const std::string key = "\"aggregator.frame_blocks.0.attn.proj.weight\"";
  const size_t at = st.find("data_offsets", st.find(key));
  REQUIRE(at < 8 + hlen);
  const uint64_t begin = std::strtoull(st.c_str() + st.find('[', at) + 1, nullptr, 10);
  const float big = std::numeric_limits<float>::max();
  std::memcpy(st.data() + 8 + hlen + begin, &big, 4);
  const auto dir = test::fresh_dir("weights_bf16_range");
  const std::string in = (dir / "in.safetensors").string(), out = (dir / "out.surew").string();
  test::write_bytes(in, st);
  wt::ConvertOptions o;
  o.arch_json_path = test::tiny_arch_json();
  wt::ConvertReport rep;
  REQUIRE(wt::convert_checkpoint(in, out, o, &rep).ok());  // f32 keeps it
  std::filesystem::remove(out);
  o.dtype = DType::bf16;
  const Status s = wt::convert_checkpoint(in, out, o, &rep);
  REQUIRE(!s.ok());
  CAPTURE(s.message());
  CHECK(
      s.message().find("aggregator.frame_blocks.0.attn.proj.weight element 0 is finite but outside the bf16 "
                       "range") != std::string::npos);
  CHECK(s.message().find(in) != std::string::npos);
  CHECK(rep.input_fault);
  CHECK(test::count_files(dir) == 1);  // no OUT, no OUT.tmp
}

TEST_CASE("convert: OUT is checked before any work (a folder, a missing folder)") {
  const auto dir = test::fresh_dir("weights_out");
  wt::ConvertOptions o;
  wt::ConvertReport rep;
  const Status folder = wt::convert_checkpoint("missing.pt", dir.string(), o, &rep);
  REQUIRE(!folder.ok());
  CHECK(folder.message().find("is a folder") != std::string::npos);
  const Status parent = wt::convert_checkpoint("missing.pt", (dir / "no/such/o.surew").string(), o, &rep);
  REQUIRE(!parent.ok());
  CHECK(parent.message().find("does not exist") != std::string::npos);
}

TEST_CASE(".surew v2: checksums find a flipped bit; a version 1 file opens with a warning") {
  const std::string path = (test::tmp_dir("weights_crc") / "small.surew").string();
  REQUIRE(wt::write_random(test::small_arch(), path, DType::f32, 4).ok());
  const std::string good = test::read_bytes(path);
  WeightsFile w;
  REQUIRE(WeightsFile::open(path, &w).ok());
  CHECK(w.version() == surew::kVersion);
  CHECK(w.warning().empty());
  CHECK(w.verify_data().ok());

  const std::string mpath = (test::tmp_dir("weights_crc") / "mutated.surew").string();
  {  // one bit of the last tensor's data
    std::string b = good;
    b[b.size() - 70] ^= 0x10;
    test::write_bytes(mpath, b);
    WeightsFile m;
    REQUIRE(WeightsFile::open(mpath, &m).ok());  // the structure is intact
    const Status s = m.verify_data();
    REQUIRE(!s.ok());
    CHECK(s.message().find("checksum mismatch") != std::string::npos);
  }
  {  // the header checksum itself
    std::string b = good;
    b[surew::kOffHeaderCrc] ^= 1;
    test::write_bytes(mpath, b);
    WeightsFile m;
    const Status s = WeightsFile::open(mpath, &m);
    REQUIRE(!s.ok());
    CHECK(s.message().find("header checksum mismatch") != std::string::npos);
  }
  {  // version 1: no header checksum, table entries without crc32, same blobs at the same offsets
    uint64_t table_off, table_len;
    std::memcpy(&table_off, good.data() + surew::kOffTableOffset, 8);
    std::memcpy(&table_len, good.data() + surew::kOffTableBytes, 8);
    std::string table;
    for (size_t p = table_off; p < table_off + table_len;) {
      uint16_t n;
      std::memcpy(&n, good.data() + p, 2);
      const size_t fixed = 2 + n + 2 + 8 * static_cast<uint8_t>(good[p + 2 + n + 1]) + 16;
      table += good.substr(p, fixed);
      p += fixed + 4;  // drop the crc32
    }
    std::string b = good.substr(0, table_off) + table;
    const size_t data_start = surew::align_up(table_off + table_len);
    b += std::string(data_start - b.size(), '\0') + good.substr(data_start);
    const uint32_t v1 = 1, zero = 0;
    const uint64_t v1_len = table.size();
    std::memcpy(b.data() + surew::kOffVersion, &v1, 4);
    std::memcpy(b.data() + surew::kOffHeaderCrc, &zero, 4);
    std::memcpy(b.data() + surew::kOffTableBytes, &v1_len, 8);
    test::write_bytes(mpath, b);
    WeightsFile m;
    const Status s = WeightsFile::open(mpath, &m);
    REQUIRE_MESSAGE(s.ok(), s.message());
    CHECK(m.version() == 1);
    CHECK(m.warning().find("version 1 has no checksums") != std::string::npos);
    CHECK(m.verify_data().ok());
    REQUIRE(m.tensors().size() == w.tensors().size());
    CHECK(to_f32(m.tensors().back()) == to_f32(w.tensors().back()));
  }
}
