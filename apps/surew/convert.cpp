// surew convert IN OUT [--dtype f32|bf16|q8] [--arch ARCH.json] [--merge IN2]
#include "weights_tools/convert.h"

#include <chrono>
#include <cstdio>

#include "apps/command.h"
#include "apps/signals.h"
#include "apps/surew/claim_output.h"
#include "weights_tools/surew_writer.h"

namespace {

int run(int argc, char** argv) {
  sure::cli::Args args(argc, argv);
  if (args.flag("help")) {
    std::printf(
        "usage: surew convert IN OUT [--dtype f32|bf16|q8] [--arch ARCH.json] [--merge IN2]\n"
        "  IN     PyTorch checkpoint (.pt zip, optional top-level 'model' key) or .safetensors\n"
        "  OUT    .surew file to write (atomically: temp file + rename)\n"
        "  --dtype  f32 (default), bf16 (matrix/conv weights only; RNE; the rest stays f32) or q8 (DINO's\n"
        "           and the aggregator's linear layers and the camera head's MLPs 8-bit, blocks of 32 with\n"
        "           an fp32 scale; the first blocks, the rest of the camera head and the convolutions bf16:\n"
        "           what --precision q8 runs)\n"
        "  --arch   JSON with values the shapes cannot determine (e.g. selected_layers, iterations)\n"
        "  --merge  SURE-Map sigma-head checkpoint (state dict, or the dict under 'sigma_head'), stored "
        "under\n"
        "           the prefix sigma_head.\n");
    return 0;
  }
  sure::wt::ConvertOptions opts;
  const std::string dtype = args.get("dtype", "f32");
  opts.arch_json_path = args.get("arch");
  opts.merge_path = args.get("merge");
  const auto pos = args.positional();
  if (const std::string e = args.leftover(); !e.empty()) {
    std::fprintf(stderr, "surew convert: %s\n", e.c_str());
    return 2;
  }
  if (dtype == "f32")
    opts.dtype = sure::DType::f32;
  else if (dtype == "bf16")
    opts.dtype = sure::DType::bf16;
  else if (dtype == "q8")
    opts.dtype = sure::DType::q8;
  else {
    std::fprintf(stderr, "surew convert: --dtype must be f32, bf16 or q8, not '%s'\n", dtype.c_str());
    return 2;
  }
  if (pos.size() != 2) {
    std::fprintf(stderr, "surew convert: expected IN and OUT (see --help)\n");
    return 2;
  }
  sure::cli::OutputLock lock;
  if (!sure::cli::claim_output("convert", pos[1], &lock)) return 2;
  const auto t0 = std::chrono::steady_clock::now();
  sure::wt::ConvertReport rep;
  const std::string tmp = sure::wt::SurewWriter::temp_path(pos[1]);
  sure::cli::register_temp(tmp);  // removed if a signal ends us
  const sure::Status st = sure::wt::convert_checkpoint(pos[0], pos[1], opts, &rep);
  sure::cli::unregister_temp(tmp);
  if (!st.ok()) {
    std::fprintf(stderr, "surew convert: %s\n", st.message().c_str());
    return rep.input_fault ? 2 : 1;
  }
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::printf("wrote %s: %zu tensors, %lld parameters, %llu bytes, %s, %.2f s\n", pos[1].c_str(), rep.tensors,
              static_cast<long long>(rep.parameters), static_cast<unsigned long long>(rep.file_bytes),
              dtype.c_str(), s);
  return 0;
}

const sure::cli::Command kCmd{"convert", "checkpoint (.pt / .safetensors) to .surew", run};

}  // namespace
