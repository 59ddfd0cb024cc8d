// surew verify FILE: full validation (header, table, alignment, architecture, every tensor's name and shape),
// the checksums (version 2) and a scan of every value for NaN/Inf.
#include <cmath>
#include <cstdio>

#include "apps/command.h"
#include "runtime/format/weights_file.h"

namespace {

int run(int argc, char** argv) {
  sure::cli::Args args(argc, argv);
  if (args.flag("help")) {
    std::printf(
        "usage: surew verify FILE\n"
        "  Validates a .surew file (magic, version, size, table bounds, alignment, architecture, presence "
        "and\n"
        "  shape of every tensor), checks every tensor's CRC-32 (version 2 files; version 1 has none: a "
        "warning)\n"
        "  and scans every value for NaN/Inf. Exit 0 if valid, 2 if not.\n");
    return 0;
  }
  const auto pos = args.positional();
  if (const std::string e = args.leftover(); !e.empty()) {
    std::fprintf(stderr, "surew verify: %s\n", e.c_str());
    return 2;
  }
  if (pos.size() != 1) {
    std::fprintf(stderr, "surew verify: expected one FILE (see --help)\n");
    return 2;
  }
  sure::WeightsFile w;
  if (const sure::Status st = sure::WeightsFile::open(pos[0], &w); !st.ok()) {
    std::fprintf(stderr, "surew verify: %s\n", st.message().c_str());
    return 2;
  }
  if (const std::string warn = w.warning(); !warn.empty())
    std::fprintf(stderr, "surew verify: warning: %s\n", warn.c_str());
  if (const sure::Status st = w.verify_data(); !st.ok()) {
    std::fprintf(stderr, "surew verify: %s\n", st.message().c_str());
    return 2;
  }
  for (const auto& t : w.tensors()) {
    const std::vector<float> v = sure::to_f32(t);
    for (size_t i = 0; i < v.size(); ++i)
      if (!std::isfinite(v[i])) {
        std::fprintf(stderr, "surew verify: %s: tensor %s element %zu is not finite\n", pos[0].c_str(),
                     t.name.c_str(), i);
        return 2;
      }
  }
  std::printf("%s: OK (%zu tensors, %lld bytes)\n", pos[0].c_str(), w.tensors().size(),
              static_cast<long long>(w.file_bytes()));
  return 0;
}

const sure::cli::Command kCmd{"verify", "full validation of a .surew file", run};

}  // namespace
