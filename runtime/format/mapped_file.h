// A read-only memory map of a whole file (movable, not copyable). An empty file maps to size 0, data null.
// Every input file of the runtime and the weights tools is opened by open_regular(): without blocking (a FIFO
// never stalls open()) and only if it is a regular file.
#pragma once

#include <cstdint>
#include <string>

#include "runtime/format/status.h"

namespace sure {

// `path` opened read-only; *size receives its size. The caller closes *fd. Errors name the path.
Status open_regular(const std::string& path, int* fd, uint64_t* size);
// The whole regular file `path`, refused when it is larger than max_bytes.
Status read_small_file(const std::string& path, uint64_t max_bytes, std::string* out);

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
