// The one table of the tensors an architecture has: official names, shapes and order, and what each tensor
// is. The .surew validator, convert and random weights, the network's loaders and the architecture inference
// all read it, so a tensor's name and shape are written once (tensor_table.cpp).
#pragma once

#include <cstdint>
#include <string>
#include <string_view>
#include <unordered_map>
#include <vector>

#include "runtime/format/arch.h"
#include "runtime/format/dtype.h"
#include "runtime/format/status.h"

namespace sure {

// What a tensor is, so that a per-tensor storage choice (a narrower dtype, a quantisation) can be made from
// the table alone.
enum class TensorRole : uint8_t {
  linear,  // a Linear layer's weight [out, in] (the loaders pack it for the GEMM)
  conv,    // a convolution's weight [out, in, kh, kw] (ConvTranspose2d: [in, out, kh, kw])
  param,   // everything else: biases, norm weights, LayerScale gammas, tokens, position embeddings
};

struct TensorSpec {
  std::string name;
  std::vector<int64_t> shape;
  TensorRole role = TensorRole::param;
};

class TensorTable {
 public:
  // Every tensor the architecture requires, in the official state-dict order, then point_head.* and
  // sigma_head.*.
  explicit TensorTable(const Arch&);

  const std::vector<TensorSpec>& specs() const { return specs_; }
  const TensorSpec* find(std::string_view name) const;  // null if the architecture has no such tensor

  // The tensor set `have` (any order) must equal specs() by names and shapes: the error names the first
  // missing tensor, wrong shape, duplicate or unexpected tensor.
  Status check(const std::vector<TensorSpec>& have) const;

 private:
  std::vector<TensorSpec> specs_;
  std::unordered_map<std::string, size_t> index_;
};

// The compute modes (Model::open, --precision): fp32; bf16 and q8 narrow the weights weight_dtype() names,
// and the KV cache (bf16 / q8: SessionOptions::kv_type).
enum class Precision : uint8_t { fp32, bf16, q8 };

// The one precision rule, tensor by tensor: the type a weight is packed in under precision p (Model::load),
// which is also the type a q8 file stores it in (surew convert / random --dtype q8: wt::stored_dtype), so
// that a q8 file runs bit for bit as the fp32 file under --precision q8. f32, bf16 or q8; every param f32,
// and every tensor f32 under fp32. The rule's rows, first match by name: tensor_table.cpp kPrecisionRules.
DType weight_dtype(const TensorSpec& t, Precision p);

// Shorthands: TensorTable(arch).specs() and TensorTable(arch).check(have).
std::vector<TensorSpec> expected_tensors(const Arch&);
Status check_tensor_set(const Arch&, const std::vector<TensorSpec>& have);

}  // namespace sure
