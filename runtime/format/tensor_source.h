// A source of stored tensors by name, so the network's loaders read the mmap'd weights file and a test's
// filter of it (a tensor left out) the same way.
#pragma once

#include <functional>
#include <string_view>

#include "runtime/format/status.h"

namespace sure {

class WeightsFile;
struct TensorView;

struct TensorSource {
  std::function<const TensorView*(std::string_view name)> find;  // null if absent
  std::function<void(const TensorView&)> release;                // the loader is done with the tensor
  std::function<Status(const TensorView&)> check;                // its checksum, before the loader reads it
};

// Over WeightsFile::find, WeightsFile::release and WeightsFile::check. The file must outlive the returned source.
TensorSource tensor_source(const WeightsFile& wf);

}  // namespace sure
