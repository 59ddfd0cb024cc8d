// A source of named tensors as fp32, so the heads load the same way from the mmap'd weights file and from a
// test's own reader of a golden safetensors file.
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <string_view>
#include <vector>

#include "runtime/format/status.h"

namespace sure {

class WeightsFile;

// Fills *shape and an fp32 copy in *data; returns false (touching nothing) if the tensor is absent.
using TensorFetch =
    std::function<bool(std::string_view name, std::vector<int64_t>* shape, std::vector<float>* data)>;

// Over WeightsFile::find + to_f32. The file must outlive the returned function.
TensorFetch tensor_fetch(const WeightsFile& wf);

// Fetches `name` and checks its shape against `expected` (an entry < 0 matches any size). Errors name the
// tensor and both shapes. `shape` may be null.
Status fetch_checked(const TensorFetch& fetch, const std::string& name, const std::vector<int64_t>& expected,
                     std::vector<float>* data, std::vector<int64_t>* shape = nullptr);

}  // namespace sure
