// The golden tiny LingBot-Map (random weights) with its tiny σ head merged, as .surew: converted once into
// the build tree for the app suites that run the binaries on it.
#pragma once

#include <doctest/doctest.h>

#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <string>
#include <vector>

#include "tests/test_support.h"
#include "weights_tools/convert.h"

namespace sure::test {

inline std::filesystem::path tiny_model() {
  namespace fs = std::filesystem;
  const fs::path dir = shared_dir() / "golden/lingbot-tiny-a";
  const fs::path out = tmp_dir("apps_models") / "tiny-a-sigma.surew";
  if (fs::exists(out)) return out;
  const fs::path arch = tmp_dir("apps_models") / "tiny-a.arch.json";
  std::ofstream(arch)
      << "{\"selected_layers\":[1,3,4,5],\"num_heads\":2,\"dino\":{\"num_heads\":2},"
         "\"camera_head\":{\"num_heads\":2,\"iterations\":4},\"sigma_head\":{\"num_heads\":8}}";
  sure::wt::ConvertOptions o;
  o.arch_json_path = arch.string();
  o.merge_path = (dir / "sigma_head/weights.pt").string();
  const sure::Status st = sure::wt::convert_checkpoint((dir / "weights.pt").string(), out.string(), o);
  if (!st.ok()) FAIL("convert_checkpoint: " << st.message());
  return out;
}

// dir/overflow.surew: the golden tiny model with the first output row of a linear layer set to the largest
// float, so that its weights are finite (convert and verify accept them) and every value it produces
// overflows.
inline std::filesystem::path overflow_model(const std::filesystem::path& dir) {
  namespace fs = std::filesystem;
  std::ifstream in(shared_dir() / "golden/lingbot-tiny-a/weights.safetensors", std::ios::binary);
  std::string st((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  uint64_t hlen = 0;
  REQUIRE(st.size() > 8);
  std::memcpy(&hlen, st.data(), 8);
  const size_t at = st.find("data_offsets", st.find("\"aggregator.frame_blocks.0.attn.proj.weight\""));
  REQUIRE(at < 8 + hlen);
  const uint64_t begin = std::strtoull(st.c_str() + st.find('[', at) + 1, nullptr, 10);
  const std::vector<float> row(128, std::numeric_limits<float>::max());
  std::memcpy(st.data() + 8 + hlen + begin, row.data(), row.size() * 4);
  std::ofstream(dir / "overflow.safetensors", std::ios::binary) << st;
  sure::wt::ConvertOptions o;
  o.arch_json_path =
      (fs::path(__FILE__).parent_path().parent_path() / "weights/lingbot-tiny-a.arch.json").string();
  const fs::path model = dir / "overflow.surew";
  fs::remove(model);
  const sure::Status cs =
      sure::wt::convert_checkpoint((dir / "overflow.safetensors").string(), model.string(), o);
  REQUIRE_MESSAGE(cs.ok(), cs.message());
  return model;
}

}  // namespace sure::test
