// A read-only memory map of a whole file (movable, not copyable). An empty file maps to size 0, data null.
#pragma once

#include <cstdint>
#include <string>

#include "runtime/format/status.h"

namespace sure {

class MappedFile {
 public:
  MappedFile() = default;
  ~MappedFile();
  MappedFile(MappedFile&& o) noexcept;
  MappedFile& operator=(MappedFile&& o) noexcept;
  MappedFile(const MappedFile&) = delete;
  MappedFile& operator=(const MappedFile&) = delete;

  static Status open(const std::string& path, MappedFile* out);

  const uint8_t* data() const { return data_; }
  uint64_t size() const { return size_; }
  const std::string& path() const { return path_; }
  // Drops the resident pages wholly inside [p, p + n) from this process (madvise MADV_DONTNEED). The mapping
  // stays valid: a later read faults the pages back in from the file. Lets a loader that copies what it
  // needs keep the peak resident size near one copy of the weights instead of two.
  void release(const void* p, uint64_t n) const;

 private:
  void reset();
  const uint8_t* data_ = nullptr;
  uint64_t size_ = 0;
  std::string path_;
};

}  // namespace sure
