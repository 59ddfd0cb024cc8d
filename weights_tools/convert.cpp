#include "weights_tools/convert.h"

#include <unistd.h>

#include <filesystem>
#include <unordered_map>

#include "runtime/format/mapped_file.h"
#include "runtime/format/surew_format.h"
#include "weights_tools/checkpoint.h"
#include "weights_tools/surew_writer.h"

namespace sure::wt {

DType stored_dtype(const TensorSpec& spec, DType requested) {
  // q8: each weight as Model::load packs it under --precision q8 (the table's one rule), so that the q8 file
  // loads bit for bit as the fp32 file does under --precision q8.
  if (requested == DType::q8) return weight_dtype(spec, Precision::q8);
  return spec.role == TensorRole::param ? DType::f32 : requested;
}

Status check_output(const std::string& out) {
  std::error_code ec;
  if (std::filesystem::is_directory(out, ec)) return Status::Error(out + " is a folder, not a file name");
  const std::filesystem::path parent = std::filesystem::path(out).parent_path();
  const std::string dir = parent.empty() ? "." : parent.string();
  if (!std::filesystem::is_directory(dir, ec))
    return Status::Error(out + ": folder " + dir + " does not exist");
  if (::access(dir.c_str(), W_OK) != 0) return Status::Error(out + ": folder " + dir + " is not writable");
  return Status::Ok();
}

namespace {

// Everything read and checked from the inputs before OUT is created.
struct Prepared {
  Checkpoint main, merge;
  std::vector<const SourceTensor*> all;
  std::vector<std::string> names;
  std::unordered_map<std::string, size_t> by_name;
  Arch arch;
};

Status prepare(const std::string& in, const ConvertOptions& opts, Prepared* p) {
  SURE_RETURN_IF_ERROR(read_checkpoint(in, &p->main));
  for (const auto& t : p->main.tensors) {
    p->all.push_back(&t);
    p->names.push_back(t.name);
  }
  if (!opts.merge_path.empty()) {
    SURE_RETURN_IF_ERROR(read_checkpoint(opts.merge_path, &p->merge));
    for (const auto& t : p->merge.tensors) {
      p->all.push_back(&t);
      p->names.push_back("sigma_head." + t.name);
    }
  }
  std::vector<TensorSpec> have;
  for (size_t i = 0; i < p->all.size(); ++i) {
    if (!p->by_name.emplace(p->names[i], i).second) return Status::Error("duplicate tensor " + p->names[i]);
    have.push_back({p->names[i], p->all[i]->shape});
  }
  const TensorShapeLookup lookup = [&](std::string_view n) -> const std::vector<int64_t>* {
    const auto it = p->by_name.find(std::string(n));
    return it == p->by_name.end() ? nullptr : &p->all[it->second]->shape;
  };
  if (!opts.arch_json_path.empty()) {
    std::string json;
    SURE_RETURN_IF_ERROR(read_small_file(opts.arch_json_path, surew::kMaxArchBytes, &json));
    const Status st = arch_from_json(json, &p->arch);
    if (!st.ok()) return Status::Error(opts.arch_json_path + ": " + st.message());
  }
  if (const Status st = infer_arch(lookup, &p->arch); !st.ok())
    return Status::Error(in + ": " + st.message());
  if (const Status st = check_tensor_set(p->arch, have); !st.ok())
    return Status::Error(in + ": " + st.message());
  return Status::Ok();
}

}  // namespace

Status convert_checkpoint(const std::string& in, const std::string& out, const ConvertOptions& opts,
                          ConvertReport* report) {
  ConvertReport local;
  ConvertReport& rep = report ? *report : local;
  rep.input_fault = true;
  if (opts.dtype != DType::f32 && opts.dtype != DType::bf16 && opts.dtype != DType::q8)
    return Status::Error("convert: --dtype must be f32, bf16 or q8");
  SURE_RETURN_IF_ERROR(check_output(out));
  Prepared p;
  SURE_RETURN_IF_ERROR(prepare(in, opts, &p));
  std::vector<SurewEntry> entries;
  int64_t params = 0;
  for (const auto& s : expected_tensors(p.arch)) {
    entries.push_back({s.name, stored_dtype(s, opts.dtype), s.shape});
    params += numel(s.shape);
  }
  SurewWriter w;
  rep.input_fault = false;
  SURE_RETURN_IF_ERROR(w.begin(out, p.arch, entries));
  std::vector<uint8_t> src, dst;
  for (const auto& e : entries) {
    const size_t k = p.by_name.at(e.name);
    const SourceTensor& t = *p.all[k];
    const int64_t n = t.numel();
    src.resize(static_cast<size_t>(n) * dtype_size(t.dtype));
    gather(t, src.data());
    if (const int64_t bad = first_nonfinite(t.dtype, src.data(), n); bad >= 0) {
      rep.input_fault = true;
      const std::string& file = k < p.main.tensors.size() ? in : opts.merge_path;
      return Status::Error(
          strformat("%s: tensor %s element %lld is not finite (NaN or Inf): a corrupt checkpoint",
                    file.c_str(), t.name.c_str(), static_cast<long long>(bad)));
    }
    if (t.dtype == e.dtype) {
      SURE_RETURN_IF_ERROR(w.write(src.data(), src.size()));
    } else if (e.dtype == DType::q8) {  // one tensor's fp32 values at a time, never the model's
      std::vector<float> f(static_cast<size_t>(n));
      convert_to_f32(t.dtype, src.data(), n, f.data());
      SURE_RETURN_IF_ERROR(w.write_q8(f.data(), e.shape));
    } else {
      dst.resize(static_cast<size_t>(n) * dtype_size(e.dtype));
      convert_dtype(t.dtype, src.data(), e.dtype, dst.data(), n);
      if (const int64_t big = first_nonfinite(e.dtype, dst.data(), n); big >= 0) {  // |x| > bf16's max
        rep.input_fault = true;
        return Status::Error(
            strformat("%s: tensor %s element %lld is finite but outside the %s range: convert "
                      "with --dtype f32",
                      (k < p.main.tensors.size() ? in : opts.merge_path).c_str(), t.name.c_str(),
                      static_cast<long long>(big), dtype_name(e.dtype)));
      }
      SURE_RETURN_IF_ERROR(w.write(dst.data(), dst.size()));
    }
  }
  SURE_RETURN_IF_ERROR(w.finish());
  p.arch.given.clear();
  rep.arch = p.arch;
  rep.tensors = entries.size();
  rep.parameters = params;
  rep.file_bytes = w.file_bytes();
  return Status::Ok();
}

}  // namespace sure::wt
