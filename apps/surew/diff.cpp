// surew diff A B: per-tensor max |a - b| (after conversion to fp32) of two .surew files.
#include <cmath>
#include <cstdio>

#include "apps/command.h"
#include "runtime/format/weights_file.h"

namespace {

int run(int argc, char** argv) {
  sure::cli::Args args(argc, argv);
  if (args.flag("help")) {
    std::printf(
        "usage: surew diff A B [--all]\n"
        "  Per-tensor max |a - b| of two .surew files (values compared in fp32). Prints tensors that differ\n"
        "  (--all: every tensor), then a summary. Exit 0 if all tensors are identical in value, 1 "
        "otherwise;\n"
        "  tensors present in only one file or with different shapes are reported and count as "
        "differences.\n");
    return 0;
  }
  const bool all = args.flag("all");
  if (const std::string e = args.leftover(); !e.empty()) {
    std::fprintf(stderr, "surew diff: %s\n", e.c_str());
    return 2;
  }
  const auto pos = args.positional();
  if (pos.size() != 2) {
    std::fprintf(stderr, "surew diff: expected two files A B (see --help)\n");
    return 2;
  }
  sure::WeightsFile a, b;
  for (int k = 0; k < 2; ++k)
    if (const sure::Status st = sure::WeightsFile::open(pos[k], k ? &b : &a); !st.ok()) {
      std::fprintf(stderr, "surew diff: %s\n", st.message().c_str());
      return 2;
    }
  size_t differing = 0;
  double worst = 0;
  std::string worst_name;
  for (const auto& ta : a.tensors()) {
    const sure::TensorView* tb = b.find(ta.name);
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
    const auto va = sure::to_f32(ta), vb = sure::to_f32(*tb);
    double m = 0;
    for (size_t i = 0; i < va.size(); ++i) {
      const double d = std::fabs(static_cast<double>(va[i]) - vb[i]);
      if (!(d <= m)) m = std::isnan(d) ? INFINITY : d;
    }
    if (m > 0) ++differing;
    if (m > worst || worst_name.empty()) worst = m, worst_name = ta.name;
    if (m > 0 || all)
      std::printf("%-70s max|d| %.6g  (%s vs %s)\n", ta.name.c_str(), m, sure::dtype_name(ta.dtype),
                  sure::dtype_name(tb->dtype));
  }
  for (const auto& tb : b.tensors())
    if (!a.find(tb.name)) {
      std::printf("%-70s only in B\n", tb.name.c_str());
      ++differing;
    }
  std::printf("%zu of %zu tensors differ; largest max|d| %.6g (%s)\n", differing, a.tensors().size(), worst,
              worst_name.c_str());
  return differing ? 1 : 0;
}

const sure::cli::Command kCmd{"diff", "per-tensor max |difference| of two .surew files", run};

}  // namespace
