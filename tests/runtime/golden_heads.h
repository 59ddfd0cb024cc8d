// Shared by test_dpt and test_sigma_head: the golden lingbot-tiny-a weights converted through the real path
// (convert_checkpoint -> .surew -> WeightsFile), expected tensors read with the weights helper's checkpoint
// reader, and the acceptance error measure max|Δ| / max|ref|.
#pragma once

#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "runtime/format/weights_file.h"
#include "tests/test_support.h"
#include "weights_tools/checkpoint.h"
#include "weights_tools/convert.h"

namespace sure::test {

struct ExpectedTensors {
  wt::Checkpoint ck;
  std::map<std::string, const wt::SourceTensor*> by_name;

  bool open(const std::string& path) {
    Status st = wt::read_checkpoint(path, &ck);
    if (!st.ok()) {
      FAIL_CHECK(st.message());
      return false;
    }
    for (const auto& t : ck.tensors) by_name[t.name] = &t;
    return true;
  }
  std::vector<float> get(const std::string& name, std::vector<int64_t>* shape = nullptr) const {
    auto it = by_name.find(name);
    REQUIRE_MESSAGE(it != by_name.end(), "missing expected tensor " << name);
    const wt::SourceTensor& t = *it->second;
    REQUIRE(t.dtype == DType::f32);
    std::vector<float> v(size_t(t.numel()));
    wt::gather(t, v.data());
    if (shape) *shape = t.shape;
    return v;
  }
};

inline double rel_err(const float* a, const float* ref, size_t n) {
  double d = 0, m = 0;
  for (size_t i = 0; i < n; ++i) {
    d = std::max(d, std::fabs(double(a[i]) - double(ref[i])));
    m = std::max(m, std::fabs(double(ref[i])));
  }
  return m > 0 ? d / m : d;
}

// golden/lingbot-tiny-a/weights.pt (optionally merged with sigma_head/weights.pt) converted once per process
// into the build tree. Null (with a failed check) if conversion or opening fails.
inline const WeightsFile* tiny_heads_weights(bool with_sigma) {
  static std::unique_ptr<WeightsFile> files[2];
  static bool tried[2] = {false, false};
  const int i = with_sigma ? 1 : 0;
  if (!tried[i]) {
    tried[i] = true;
    const auto dir = shared_dir() / "golden/lingbot-tiny-a";
    const auto tmp = tmp_dir("heads");
    // The one value shapes cannot tell: the tiny case collects layers [1, 3, 4, 5] (README §3).
    const auto arch_json = tmp / "tiny-a.arch.json";
    if (std::FILE* f = std::fopen(arch_json.string().c_str(), "w")) {
      std::fputs("{\"selected_layers\":[1,3,4,5]}", f);
      std::fclose(f);
    }
    wt::ConvertOptions opt;
    opt.arch_json_path = arch_json.string();
    if (with_sigma) opt.merge_path = (dir / "sigma_head/weights.pt").string();
    const auto out = tmp / (with_sigma ? "tiny-a-sigma.surew" : "tiny-a.surew");
    Status st = wt::convert_checkpoint((dir / "weights.pt").string(), out.string(), opt);
    if (!st.ok()) {
      FAIL_CHECK("convert: " << st.message());
      return nullptr;
    }
    auto wf = std::make_unique<WeightsFile>();
    st = WeightsFile::open(out.string(), wf.get());
    if (!st.ok()) {
      FAIL_CHECK("open: " << st.message());
      return nullptr;
    }
    files[i] = std::move(wf);
  }
  return files[i].get();
}

}  // namespace sure::test
