// surew diff A B: per-tensor max |a - b| (after conversion to fp32) of two tensor files: .surew weights, or
// safetensors / PyTorch files (a checkpoint, or the outputs `suremap infer --dump` writes), told apart by
// content. B is the reference of the relative figure max|a - b| / max|b|.
#include <cmath>
#include <cstdio>
#include <cstring>

#include "apps/command.h"
#include "runtime/format/mapped_file.h"
#include "runtime/format/surew_format.h"
#include "runtime/format/weights_file.h"
#include "weights_tools/checkpoint.h"

namespace {

// The tensors of one file, by name, whichever kind it is; values() gives a tensor's elements in fp32.
struct TensorFile {
  struct Entry {
    std::string name;
    std::vector<int64_t> shape;
    sure::DType dtype;
  };
  sure::WeightsFile surew;
  sure::wt::Checkpoint checkpoint;
  bool is_surew = false;
  std::vector<Entry> entries;

  sure::Status open(const std::string& path) {
    sure::MappedFile file;  // a regular file, opened without blocking
    SURE_RETURN_IF_ERROR(sure::MappedFile::open(path, &file));
    is_surew = file.size() >= sizeof sure::surew::kMagic &&
               std::memcmp(file.data(), sure::surew::kMagic, sizeof sure::surew::kMagic) == 0;
    if (is_surew) {
      SURE_RETURN_IF_ERROR(sure::WeightsFile::open(path, &surew));
      for (const auto& t : surew.tensors()) entries.push_back({t.name, t.shape, t.dtype});
    } else {
      SURE_RETURN_IF_ERROR(sure::wt::read_checkpoint(path, &checkpoint));
      for (const auto& t : checkpoint.tensors) entries.push_back({t.name, t.shape, t.dtype});
    }
    return sure::Status::Ok();
  }
  const Entry* find(const std::string& name) const {
    for (const Entry& e : entries)
      if (e.name == name) return &e;
    return nullptr;
  }
  std::vector<float> values(size_t i) const {
    if (is_surew) return sure::to_f32(surew.tensors()[i]);
    const sure::wt::SourceTensor& t = checkpoint.tensors[i];
    std::vector<uint8_t> raw(static_cast<size_t>(t.numel() * sure::dtype_size(t.dtype)));
    sure::wt::gather(t, raw.data());
    std::vector<float> v(static_cast<size_t>(t.numel()));
    sure::convert_to_f32(t.dtype, raw.data(), t.numel(), v.data());
    return v;
  }
};

// max |x| over v (a NaN counts as infinite).
double max_abs(const std::vector<float>& a, const std::vector<float>* b = nullptr) {
  double m = 0;
  for (size_t i = 0; i < a.size(); ++i) {
    const double d = std::fabs(b ? static_cast<double>(a[i]) - (*b)[i] : a[i]);
    if (!(d <= m)) m = std::isnan(d) ? INFINITY : d;
  }
  return m;
}

struct Worst {
  double value = -1;
  std::string name;
  void see(double v, const std::string& n) {
    if (v > value) value = v, name = n;
  }
};

int run(int argc, char** argv) {
  sure::cli::Args args(argc, argv);
  if (args.flag("help")) {
    std::printf(
        "usage: surew diff A B [--all]\n"
        "  Per-tensor max |a - b| of two tensor files, values compared in fp32: .surew weights, or\n"
        "  safetensors / PyTorch files (checkpoints, or suremap infer --dump outputs: B the reference),\n"
        "  each told by its content. Prints the tensors that differ (--all: every tensor) with max|a - b|,\n"
        "  max|b| and their ratio, then a summary. Exit 0 if all tensors are identical in value, 1\n"
        "  otherwise; tensors present in only one file or with different shapes are reported and count as\n"
        "  differences.\n");
    return 0;
  }
  const bool all = args.flag("all");
  const auto pos = args.positional();
  if (const std::string e = args.leftover(); !e.empty()) {
    std::fprintf(stderr, "surew diff: %s\n", e.c_str());
    return 2;
  }
  if (pos.size() != 2) {
    std::fprintf(stderr, "surew diff: expected two files A B (see --help)\n");
    return 2;
  }
  TensorFile a, b;
  for (int k = 0; k < 2; ++k)
    if (const sure::Status st = (k ? b : a).open(pos[k]); !st.ok()) {
      std::fprintf(stderr, "surew diff: %s\n", st.message().c_str());
      return 2;
    }
  size_t differing = 0;
  Worst worst, worst_rel;
  for (size_t i = 0; i < a.entries.size(); ++i) {
    const TensorFile::Entry& ta = a.entries[i];
    const TensorFile::Entry* tb = b.find(ta.name);
    if (!tb) {
      std::printf("%-70s only in A\n", ta.name.c_str());
      ++differing;
      continue;
    }
    if (tb->shape != ta.shape) {
      std::printf("%-70s shape %s vs %s\n", ta.name.c_str(), sure::shape_str(ta.shape).c_str(),
                  sure::shape_str(tb->shape).c_str());
      ++differing;
      continue;
    }
    const auto va = a.values(i), vb = b.values(static_cast<size_t>(tb - b.entries.data()));
    const double m = max_abs(va, &vb), ref = max_abs(vb), rel = ref > 0 ? m / ref : m > 0 ? INFINITY : 0;
    if (m > 0) ++differing;
    worst.see(m, ta.name);
    worst_rel.see(rel, ta.name);
    if (m > 0 || all)
      std::printf("%-70s max|d| %.6g  max|b| %.6g  rel %.3g  (%s vs %s)\n", ta.name.c_str(), m, ref, rel,
                  sure::dtype_name(ta.dtype), sure::dtype_name(tb->dtype));
  }
  for (const auto& tb : b.entries)
    if (!a.find(tb.name)) {
      std::printf("%-70s only in B\n", tb.name.c_str());
      ++differing;
    }
  std::printf("%zu of %zu tensors differ; largest max|d| %.6g (%s); largest max|d|/max|b| %.3g (%s)\n",
              differing, a.entries.size(), std::max(worst.value, 0.0), worst.name.c_str(),
              std::max(worst_rel.value, 0.0), worst_rel.name.c_str());
  return differing ? 1 : 0;
}

const sure::cli::Command kCmd{"diff", "per-tensor max |difference| of two .surew or safetensors files", run};

}  // namespace
