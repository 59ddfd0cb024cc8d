// surew info FILE [--json]
#include <cstdio>
#include <map>

#include "apps/command.h"
#include "runtime/format/json.h"
#include "runtime/format/weights_file.h"

namespace {

int run(int argc, char** argv) {
  sure::cli::Args args(argc, argv);
  if (args.flag("help")) {
    std::printf(
        "usage: surew info FILE [--json]\n"
        "  Opens and validates a .surew file, prints its architecture, tensor count, parameters, dtypes and "
        "bytes.\n"
        "  --json  one JSON object instead of text\n");
    return 0;
  }
  const bool json = args.flag("json");
  const auto pos = args.positional();
  if (const std::string e = args.leftover(); !e.empty()) {
    std::fprintf(stderr, "surew info: %s\n", e.c_str());
    return 2;
  }
  if (pos.size() != 1) {
    std::fprintf(stderr, "surew info: expected one FILE (see --help)\n");
    return 2;
  }
  sure::WeightsFile w;
  if (const sure::Status st = sure::WeightsFile::open(pos[0], &w); !st.ok()) {
    std::fprintf(stderr, "surew info: %s\n", st.message().c_str());
    return 2;
  }
  if (const std::string warn = w.warning(); !warn.empty())
    std::fprintf(stderr, "surew info: warning: %s\n", warn.c_str());
  int64_t params = 0, payload = 0;
  std::map<std::string, std::pair<int64_t, int64_t>> by_dtype;  // tensors, parameters
  for (const auto& t : w.tensors()) {
    params += t.numel();
    payload += t.nbytes();
    auto& d = by_dtype[sure::dtype_name(t.dtype)];
    d.first += 1;
    d.second += t.numel();
  }
  const std::string arch = sure::arch_to_json(w.arch());
  if (json) {
    std::string dt;
    for (const auto& [name, c] : by_dtype)
      dt += sure::strformat("%s\"%s\":{\"tensors\":%lld,\"parameters\":%lld}", dt.empty() ? "" : ",",
                            name.c_str(), static_cast<long long>(c.first), static_cast<long long>(c.second));
    std::printf(
        "{\"file\":%s,\"arch\":%s,\"tensors\":%zu,\"parameters\":%lld,\"dtypes\":{%s},\"payload_bytes\":%lld,"
        "\"file_bytes\":%lld}\n",
        sure::json_quote(pos[0]).c_str(), arch.c_str(), w.tensors().size(), static_cast<long long>(params),
        dt.c_str(), static_cast<long long>(payload), static_cast<long long>(w.file_bytes()));
    return 0;
  }
  std::printf("file        %s\n", pos[0].c_str());
  std::printf("arch        %s\n", arch.c_str());
  std::printf("tensors     %zu\n", w.tensors().size());
  std::printf("parameters  %lld\n", static_cast<long long>(params));
  for (const auto& [name, c] : by_dtype)
    std::printf("dtype %-5s %lld tensors, %lld parameters\n", name.c_str(), static_cast<long long>(c.first),
                static_cast<long long>(c.second));
  std::printf("bytes       %lld payload, %lld file\n", static_cast<long long>(payload),
              static_cast<long long>(w.file_bytes()));
  return 0;
}

const sure::cli::Command kCmd{"info", "architecture, tensors, parameters, dtypes and bytes of a .surew file",
                              run};

}  // namespace
