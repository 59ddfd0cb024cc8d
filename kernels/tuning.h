// Run-time tuning: the GEMM variants' blocking (kernels/gemm/gemm_kernels.h) can be replaced without a
// rebuild, so a user tunes for their own CPU. `suremap bench kernels --sweep` times candidate blockings on
// the model's shapes and prints the best as a tuning file; SURE_TUNING=FILE loads one at start (the apps
// check it and stop with a one-line error when it is malformed).
//
// Tuning file: one line per variant, '#' starts a comment, blank lines are ignored:
//
//     f32_gemm_6x16__avx2 kc=256 mc=96 nc=512
//
// kc: the K block (even for bf16 variants, a multiple of 32 for q8, 16..8192); mc: rows per task (a multiple
// of the variant's mr, up to 4096); nc: columns per task (a multiple of its panel width, up to 8192). The
// blocking sets the order of the K sums, so it changes results in the last bits; the thread count never does.
#pragma once

#include <string>

#include "kernels/gemm/gemm_kernels.h"

namespace sure::kernels {

// The blocking `v` runs with: the override if one is set, else its default.
GemmBlocking gemm_blocking(const GemmVariant& v);

// Overrides one variant's blocking; false (and `error`) for an unknown name or an invalid blocking.
bool set_gemm_blocking(const std::string& variant, GemmBlocking b, std::string* error);
void reset_gemm_blocking();  // every variant back to its default

// Applies a tuning file's text (all or nothing); `error` names the line and the problem.
bool apply_tuning(const std::string& text, std::string* error);

// One tuning-file line for `v` with blocking `b`.
std::string tuning_line(const GemmVariant& v, GemmBlocking b);

}  // namespace sure::kernels
