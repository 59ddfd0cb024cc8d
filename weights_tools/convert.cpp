#include "weights_tools/convert.h"

#include <fstream>
#include <sstream>
#include <unordered_map>

#include "weights_tools/checkpoint.h"
#include "weights_tools/surew_writer.h"

namespace sure::wt {

DType stored_dtype(const std::string& name, const std::vector<int64_t>& shape, DType requested) {
  if (requested == DType::f32) return DType::f32;
  const bool is_weight = name.size() >= 6 && name.compare(name.size() - 6, 6, "weight") == 0;
  return is_weight && shape.size() >= 2 ? requested : DType::f32;
}

namespace {

Status read_text(const std::string& path, std::string* out) {
  std::ifstream f(path, std::ios::binary);
  if (!f) return Status::Error("cannot open " + path);
  std::ostringstream ss;
  ss << f.rdbuf();
  *out = ss.str();
  return Status::Ok();
}

}  // namespace

Status convert_checkpoint(const std::string& in, const std::string& out, const ConvertOptions& opts,
                          ConvertReport* report) {
  if (opts.dtype != DType::f32 && opts.dtype != DType::bf16)
    return Status::Error("convert: --dtype must be f32 or bf16");
  Checkpoint main, merge;
  SURE_RETURN_IF_ERROR(read_checkpoint(in, &main));
  std::vector<const SourceTensor*> all;
  std::vector<std::string> names;
  for (const auto& t : main.tensors) {
    all.push_back(&t);
    names.push_back(t.name);
  }
  if (!opts.merge_path.empty()) {
    SURE_RETURN_IF_ERROR(read_checkpoint(opts.merge_path, &merge));
    for (const auto& t : merge.tensors) {
      all.push_back(&t);
      names.push_back("sigma_head." + t.name);
    }
  }
  std::unordered_map<std::string, size_t> by_name;
  std::vector<TensorSpec> have;
  for (size_t i = 0; i < all.size(); ++i) {
    if (!by_name.emplace(names[i], i).second) return Status::Error("duplicate tensor " + names[i]);
    have.push_back({names[i], all[i]->shape});
  }
  const TensorShapeLookup lookup = [&](std::string_view n) -> const std::vector<int64_t>* {
    const auto it = by_name.find(std::string(n));
    return it == by_name.end() ? nullptr : &all[it->second]->shape;
  };

  Arch arch;
  if (!opts.arch_json_path.empty()) {
    std::string json;
    SURE_RETURN_IF_ERROR(read_text(opts.arch_json_path, &json));
    const Status st = arch_from_json(json, &arch);
    if (!st.ok()) return Status::Error(opts.arch_json_path + ": " + st.message());
  }
  {
    const Status st = infer_arch(lookup, &arch);
    if (!st.ok()) return Status::Error(in + ": " + st.message());
  }
  {
    const Status st = check_tensor_set(arch, have);
    if (!st.ok()) return Status::Error(in + ": " + st.message());
  }

  const auto specs = expected_tensors(arch);
  std::vector<SurewEntry> entries;
  int64_t params = 0;
  for (const auto& s : specs) {
    entries.push_back({s.name, stored_dtype(s.name, s.shape, opts.dtype), s.shape});
    params += numel(s.shape);
  }
  SurewWriter w;
  SURE_RETURN_IF_ERROR(w.begin(out, arch, entries));
  std::vector<uint8_t> src, dst;
  for (const auto& e : entries) {
    const SourceTensor& t = *all[by_name.at(e.name)];
    const int64_t n = t.numel();
    src.resize(static_cast<size_t>(n) * dtype_size(t.dtype));
    gather(t, src.data());
    if (t.dtype == e.dtype) {
      SURE_RETURN_IF_ERROR(w.write(src.data(), src.size()));
    } else {
      dst.resize(static_cast<size_t>(n) * dtype_size(e.dtype));
      convert_dtype(t.dtype, src.data(), e.dtype, dst.data(), n);
      SURE_RETURN_IF_ERROR(w.write(dst.data(), dst.size()));
    }
  }
  SURE_RETURN_IF_ERROR(w.finish());
  if (report) {
    arch.given.clear();
    report->arch = arch;
    report->tensors = entries.size();
    report->parameters = params;
    report->file_bytes = w.file_bytes();
  }
  return Status::Ok();
}

}  // namespace sure::wt
