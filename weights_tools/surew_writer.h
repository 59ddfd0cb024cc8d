// Streaming .surew writer (layout: runtime/format/surew_format.h). The header and table are written first,
// then the tensors in table order, each in one or more write() calls (their CRC-32 computed on the way);
// finish() pads, writes the checksums into the table and the header, flushes, and renames the temporary file
// temp_path(PATH) onto PATH. If finish() is not reached (error, early return), the temporary file is removed,
// so a failed conversion never leaves a partial output.
#pragma once

#include <cstdint>
#include <cstdio>
#include <string>
#include <vector>

#include "runtime/format/arch.h"
#include "runtime/format/dtype.h"
#include "runtime/format/status.h"

namespace sure::wt {

struct SurewEntry {
  std::string name;
  DType dtype = DType::f32;
  std::vector<int64_t> shape;
};

class SurewWriter {
 public:
  SurewWriter() = default;
  ~SurewWriter();
  SurewWriter(const SurewWriter&) = delete;
  SurewWriter& operator=(const SurewWriter&) = delete;

  // PATH.tmp.PID: this process's temporary file for PATH (concurrent writers never share one).
  static std::string temp_path(const std::string& path);

  Status begin(const std::string& path, const Arch& arch, std::vector<SurewEntry> entries);
  Status write(const void* data, uint64_t n);  // bytes of the current tensor, in order
  // The current tensor, a q8 entry of `shape`, whole: its fp32 values quantised (kernels/gemm/q8_block.h)
  // and written as the q8 blob (int8 plane, then scales: runtime/format/dtype.h).
  Status write_q8(const float* values, const std::vector<int64_t>& shape);
  Status finish();
  uint64_t file_bytes() const { return file_bytes_; }

 private:
  Status put(const void* data, uint64_t n);
  Status pad_to(uint64_t offset);
  void abandon();

  std::string path_, tmp_;
  std::FILE* f_ = nullptr;
  std::vector<SurewEntry> entries_;
  std::vector<uint64_t> offsets_, sizes_;
  std::string meta_;               // header + architecture + table, rewritten with the checksums at finish()
  std::vector<size_t> crc_slots_;  // position of each entry's crc32 in meta_
  std::vector<uint32_t> crcs_;     // of each blob, as written
  size_t cur_ = 0;                 // tensor being written
  uint64_t cur_done_ = 0;          // bytes of it written
  uint64_t pos_ = 0;               // file position
  uint64_t file_bytes_ = 0;
};

}  // namespace sure::wt
