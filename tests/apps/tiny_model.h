// The golden tiny LingBot-Map (random weights) with its tiny σ head merged, as .surew: converted once into
// the build tree for the app suites that run the binaries on it.
#pragma once

#include <doctest/doctest.h>

#include <filesystem>
#include <fstream>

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

}  // namespace sure::test
