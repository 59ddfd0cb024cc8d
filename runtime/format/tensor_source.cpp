#include "runtime/format/tensor_source.h"

#include "runtime/format/weights_file.h"

namespace sure {

TensorSource tensor_source(const WeightsFile& wf) {
  return {[&wf](std::string_view name) { return wf.find(name); },
          [&wf](const TensorView& t) { wf.release(t); }, [&wf](const TensorView& t) { return wf.check(t); }};
}

}  // namespace sure
