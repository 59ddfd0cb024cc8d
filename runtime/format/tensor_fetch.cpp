#include "runtime/format/tensor_fetch.h"

#include "runtime/format/weights_file.h"

namespace sure {

TensorFetch tensor_fetch(const WeightsFile& wf) {
  return [&wf](std::string_view name, std::vector<int64_t>* shape, std::vector<float>* data) {
    const TensorView* t = wf.find(name);
    if (!t) return false;
    *shape = t->shape;
    *data = to_f32(*t);
    wf.release(*t);
    return true;
  };
}

Status fetch_checked(const TensorFetch& fetch, const std::string& name, const std::vector<int64_t>& expected,
                     std::vector<float>* data, std::vector<int64_t>* shape) {
  std::vector<int64_t> got;
  if (!fetch(name, &got, data)) return Status::Error(strformat("weights: missing tensor '%s'", name.c_str()));
  bool ok = got.size() == expected.size();
  for (size_t i = 0; ok && i < got.size(); ++i) ok = expected[i] < 0 || expected[i] == got[i];
  if (!ok) {
    std::string want = "[";
    for (size_t i = 0; i < expected.size(); ++i)
      want += (i ? ", " : "") + (expected[i] < 0 ? std::string("*") : std::to_string(expected[i]));
    want += "]";
    return Status::Error(strformat("weights: tensor '%s' has shape %s, expected %s", name.c_str(),
                                   shape_str(got).c_str(), want.c_str()));
  }
  if (shape) *shape = std::move(got);
  return Status::Ok();
}

}  // namespace sure
