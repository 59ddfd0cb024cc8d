// `suremap bench kernels --sweep`: the GEMM blocking sweep behind the tuning file (kernels/tuning.h).
#pragma once

#include <string>
#include <vector>

namespace sure::app {

// For every runnable SIMD GEMM variant: coordinate descent over kc, then mc, then nc (each from a candidate
// list, the others held), scoring a blocking by its summed median time over the model's large linear-layer
// shapes at each of `threads`. Prints the progress and the resulting tuning file; writes it to `out` (temp
// file + rename) when not empty. Returns the exit code.
int RunBlockingSweep(const std::vector<int>& threads, bool quick, const std::string& out);

}  // namespace sure::app
