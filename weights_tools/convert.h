// Checkpoint → .surew conversion (PyTorch .pt or safetensors in, detected by content).
#pragma once

#include <string>
#include <vector>

#include "runtime/format/arch.h"
#include "runtime/format/dtype.h"
#include "runtime/format/status.h"
#include "runtime/format/tensor_table.h"

namespace sure::wt {

struct ConvertOptions {
  // f32: every tensor f32. bf16: matrix/conv weights ("*weight" with rank >= 2) in bf16 (round to nearest
  // even), everything else (biases, norms, LayerScale, tokens, pos_embed) stays f32. q8: see stored_dtype.
  DType dtype = DType::f32;
  std::string arch_json_path;  // optional ARCH.json overriding what shapes cannot tell (selected_layers ...)
  std::string merge_path;      // optional sigma-head checkpoint, tensors go in under "sigma_head."
};

struct ConvertReport {
  Arch arch;
  size_t tensors = 0;
  int64_t parameters = 0;
  uint64_t file_bytes = 0;
  bool input_fault = false;  // a failed conversion: the input was at fault (not the writing)
};

// OUT can be created before any work: not a folder, its folder existing and writable.
Status check_output(const std::string& out);

Status convert_checkpoint(const std::string& in, const std::string& out, const ConvertOptions& opts,
                          ConvertReport* report = nullptr);

// The dtype a tensor gets in a file of the requested dtype (see ConvertOptions::dtype): f32 and bf16: linear
// and convolution weights take it, every other tensor stays f32. q8: the type --precision q8 packs it in,
// weight_dtype(spec, Precision::q8) (runtime/format/tensor_table.h).
DType stored_dtype(const TensorSpec& spec, DType requested);

}  // namespace sure::wt
