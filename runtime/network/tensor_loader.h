// The network's one way of reading weights: tensors by official name from a TensorSource, each checked
// against the architecture's TensorTable (a tensor of the table, stored with the table's shape), then copied
// to fp32 or packed for the kernels (a q8 tensor packed for the q8 GEMM as stored, otherwise dequantised).
// Every error names the tensor.
#pragma once

#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "kernels/conv/conv.h"
#include "kernels/gemm/gemm.h"
#include "runtime/format/arch.h"
#include "runtime/format/status.h"
#include "runtime/format/tensor_source.h"
#include "runtime/format/tensor_table.h"
#include "runtime/network/transformer_block.h"

namespace sure {

struct TensorView;

class TensorLoader {
 public:
  TensorLoader(TensorSource source, const Arch& arch) : source_(std::move(source)), table_(arch) {}

  const TensorTable& table() const { return table_; }

  // The stored tensor `name`, checked; the caller hands it back with release().
  Status view(const std::string& name, const TensorView** out) const;
  void release(const TensorView& t) const;

  // An fp32 copy of `name`; *shape (optional) receives its shape.
  Status vec(const std::string& name, std::vector<float>* out, std::vector<int64_t>* shape = nullptr);
  // `prefix`.weight (rows = out, the other axes flattened to in) packed as `type`, and `prefix`.bias [out].
  Status linear(const std::string& prefix, kernels::WType type, LinearW* out);
  // `prefix`.weight and `prefix`.bias [dim].
  Status norm(const std::string& prefix, float eps, LayerNormW* out);
  // `prefix`.weight [out, in, k, k] and, if the table has it, `prefix`.bias.
  Status conv(const std::string& prefix, int stride, int pad, kernels::WType type, kernels::Conv2d* out);
  // `prefix`.weight [in, out, k, k] with stride k, and `prefix`.bias.
  Status conv_transpose(const std::string& prefix, kernels::WType type, kernels::ConvTranspose2d* out);

  int64_t bytes() const { return bytes_; }  // everything copied or packed so far

 private:
  const TensorSource source_;
  const TensorTable table_;
  int64_t bytes_ = 0;
};

}  // namespace sure
