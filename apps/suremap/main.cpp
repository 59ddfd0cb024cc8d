// suremap: the SURE-Map application. Subcommands register themselves (apps/command.h).
#include <malloc.h>

#include "apps/command.h"
#include "apps/signals.h"
#include "surecore/io/atomic_file.h"

int main(int argc, char** argv) {
  // Keep freed memory in the heap instead of returning it to the kernel after every large free: page faults
  // are expensive on virtual machines (figures: docs/performance/zen3.md), and the per-frame and per-PGO
  // scratch (tens of MiB, sizes varying by a little each time) would otherwise be faulted in
  // again each time. Blocks above 32 MiB (model activations) are still mapped and unmapped directly.
  mallopt(M_MMAP_THRESHOLD, 32 << 20);
  mallopt(M_TRIM_THRESHOLD, 256 << 20);
  // One heap for every thread: each keyframe window runs on a new worker thread, whose own arena would keep
  // its freed buffers apart from the others' (the peak then depends on the arena a window lands in).
  mallopt(M_ARENA_MAX, 1);
  // Every output file is written as NAME.tmp and renamed; a signal in between removes NAME.tmp.
  sure::core::SetTempFileHook([](const std::string& tmp, bool created) {
    created ? sure::cli::register_temp(tmp) : sure::cli::unregister_temp(tmp);
  });
  return sure::cli::dispatch("suremap", argc, argv);
}
