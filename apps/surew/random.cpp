// surew random [--arch ARCH.json] OUT [--dtype f32|bf16|q8] [--seed N]
#include <chrono>
#include <cstdio>
#include <string>

#include "apps/command.h"
#include "apps/signals.h"
#include "apps/surew/claim_output.h"
#include "runtime/format/mapped_file.h"
#include "runtime/format/surew_format.h"
#include "weights_tools/convert.h"
#include "weights_tools/random_weights.h"
#include "weights_tools/surew_writer.h"

namespace {

int run(int argc, char** argv) {
  sure::cli::Args args(argc, argv);
  if (args.flag("help")) {
    std::printf(
        "usage: surew random [--arch ARCH.json] OUT [--dtype f32|bf16|q8] [--seed N]\n"
        "  Writes a .surew file with random weights for the architecture (default: the official full size,\n"
        "  1,157,943,540 parameters, 4.6 GB in f32). Streamed: memory use stays small.\n"
        "  --arch   architecture JSON (all keys optional, official defaults otherwise)\n"
        "  --dtype  f32 (default), bf16 (matrix/conv weights only) or q8 (as surew convert --dtype q8)\n"
        "  --seed   random seed (default 1)\n");
    return 0;
  }
  const std::string arch_path = args.get("arch"), dtype = args.get("dtype", "f32"),
                    seed_s = args.get("seed", "1");
  const auto pos = args.positional();
  if (const std::string e = args.leftover(); !e.empty()) {
    std::fprintf(stderr, "surew random: %s\n", e.c_str());
    return 2;
  }
  if (pos.size() != 1) {
    std::fprintf(stderr, "surew random: expected one OUT file (see --help)\n");
    return 2;
  }
  sure::DType dt;
  if (!sure::dtype_from_name(dtype, &dt) || dt == sure::DType::f16) {
    std::fprintf(stderr, "surew random: --dtype must be f32, bf16 or q8, not '%s'\n", dtype.c_str());
    return 2;
  }
  char* end = nullptr;
  const unsigned long long seed = std::strtoull(seed_s.c_str(), &end, 10);
  if (seed_s.empty() || *end) {
    std::fprintf(stderr, "surew random: --seed must be a non-negative integer\n");
    return 2;
  }
  sure::Arch arch;
  if (!arch_path.empty()) {
    std::string json;
    if (const sure::Status st = sure::read_small_file(arch_path, sure::surew::kMaxArchBytes, &json);
        !st.ok()) {
      std::fprintf(stderr, "surew random: %s\n", st.message().c_str());
      return 2;
    }
    if (const sure::Status st = sure::arch_from_json(json, &arch); !st.ok()) {
      std::fprintf(stderr, "surew random: %s: %s\n", arch_path.c_str(), st.message().c_str());
      return 2;
    }
  }
  if (const sure::Status v = sure::validate_arch(arch); !v.ok()) {
    std::fprintf(stderr, "surew random: %s%s\n", arch_path.empty() ? "" : (arch_path + ": ").c_str(),
                 v.message().c_str());
    return 2;
  }
  sure::cli::OutputLock lock;
  if (!sure::cli::claim_output("random", pos[0], &lock)) return 2;
  const auto t0 = std::chrono::steady_clock::now();
  const std::string tmp = sure::wt::SurewWriter::temp_path(pos[0]);
  sure::cli::register_temp(tmp);  // removed if a signal ends us
  const sure::Status st = sure::wt::write_random(arch, pos[0], dt, seed);
  sure::cli::unregister_temp(tmp);
  if (!st.ok()) {
    std::fprintf(stderr, "surew random: %s\n", st.message().c_str());
    return 1;
  }
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::printf("wrote %s (%s, seed %llu) in %.1f s\n", pos[0].c_str(), dtype.c_str(), seed, s);
  return 0;
}

const sure::cli::Command kCmd{"random", "random weights for an architecture (default: official size)", run};

}  // namespace
