// The .surew weights file, memory-mapped read-only and never copied (format: runtime/format/surew_format.h
// and docs/weights-format.md). open() validates everything before returning: magic, version, file size, table
// bounds, alignment, the architecture JSON, and that the tensor list equals the architecture's TensorTable by
// name and shape (no missing, no extra), then (version 2) the header checksum. Errors name the file and the
// tensor. A tensor's own checksum is checked by check() as its reader reads it (the network's loaders, before
// packing), and every tensor's by verify_data() (`surew verify`). Version 1 files (no checksums) still open;
// warning() then says so.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>
#include <unordered_map>
#include <vector>

#include "runtime/format/arch.h"
#include "runtime/format/dtype.h"
#include "runtime/format/mapped_file.h"
#include "runtime/format/status.h"
#include "runtime/format/tensor_table.h"

namespace sure {

struct TensorView {
  std::string name;
  DType dtype = DType::f32;
  std::vector<int64_t> shape;
  const void* data = nullptr;  // 64-byte aligned, inside the mapping
  uint32_t crc = 0;            // CRC-32 of the blob (version 2 files)
  int64_t numel() const { return sure::numel(shape); }
  int64_t nbytes() const { return tensor_nbytes(dtype, shape); }
};

class WeightsFile {
 public:
  WeightsFile() = default;
  WeightsFile(WeightsFile&&) noexcept = default;
  WeightsFile& operator=(WeightsFile&&) noexcept = default;
  WeightsFile(const WeightsFile&) = delete;
  WeightsFile& operator=(const WeightsFile&) = delete;

  static Status open(const std::string& path, WeightsFile* out);

  const Arch& arch() const { return arch_; }
  const TensorView* find(std::string_view name) const;  // null if absent
  const std::vector<TensorView>& tensors() const { return tensors_; }
  int64_t file_bytes() const { return static_cast<int64_t>(map_.size()); }
  const std::string& path() const { return map_.path(); }
  uint32_t version() const { return version_; }
  // "" or one line to show the user (a version 1 file: no checksums).
  std::string warning() const;
  // The tensor's CRC-32 against the table (version 2; a no-op for version 1): "tensor NAME: checksum
  // mismatch ..." without the path. Reads the tensor's bytes.
  Status check(const TensorView& t) const;
  // check() of every tensor not checked yet (those a loader never reads), the error prefixed with the path.
  Status check_rest() const;
  // check() of every tensor, the error prefixed with the path. Reads the whole file.
  Status verify_data() const;
  // Drops the tensor's (or every) resident page once its contents have been copied; views stay valid.
  void release(const TensorView& t) const { map_.release(t.data, static_cast<uint64_t>(t.nbytes())); }
  void release_all() const { map_.release(map_.data(), map_.size()); }

 private:
  Status parse_table(uint64_t table_off, uint64_t table_len, uint32_t count);

  MappedFile map_;
  uint32_t version_ = 0;
  Arch arch_;
  std::vector<TensorView> tensors_;
  std::unordered_map<std::string_view, size_t> index_;  // views into tensors_[i].name
  mutable std::vector<bool> checked_;                   // by check(), per tensor
};

// fp32 copy of any dtype (for small tensors and packing sources; q8 dequantised).
std::vector<float> to_f32(const TensorView&);

}  // namespace sure
