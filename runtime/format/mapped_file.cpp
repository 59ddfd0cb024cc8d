#include "runtime/format/mapped_file.h"

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <utility>

namespace sure {

MappedFile::~MappedFile() {
  reset();
}

MappedFile::MappedFile(MappedFile&& o) noexcept
    : data_(std::exchange(o.data_, nullptr)), size_(std::exchange(o.size_, 0)), path_(std::move(o.path_)) {}

MappedFile& MappedFile::operator=(MappedFile&& o) noexcept {
  if (this != &o) {
    reset();
    data_ = std::exchange(o.data_, nullptr);
    size_ = std::exchange(o.size_, 0);
    path_ = std::move(o.path_);
  }
  return *this;
}

void MappedFile::reset() {
  if (data_) munmap(const_cast<uint8_t*>(data_), size_);
  data_ = nullptr;
  size_ = 0;
}

void MappedFile::release(const void* p, uint64_t n) const {
  const uint64_t page = static_cast<uint64_t>(sysconf(_SC_PAGESIZE));
  const uint64_t begin = reinterpret_cast<uint64_t>(p), end = begin + n;
  const uint64_t lo = (begin + page - 1) / page * page, hi = end / page * page;  // whole pages inside
  const uint64_t map_lo = reinterpret_cast<uint64_t>(data_), map_hi = map_lo + size_;
  if (!data_ || hi <= lo || lo < map_lo || hi > map_hi) return;
  madvise(reinterpret_cast<void*>(lo), hi - lo, MADV_DONTNEED);  // advisory: failure changes nothing
}

Status open_regular(const std::string& path, int* fd, uint64_t* size) {
  const int f = ::open(path.c_str(), O_RDONLY | O_CLOEXEC | O_NONBLOCK);
  if (f < 0) return Status::Error(strformat("cannot open %s: %s", path.c_str(), std::strerror(errno)));
  struct stat st;
  if (fstat(f, &st) != 0 || !S_ISREG(st.st_mode)) {
    ::close(f);
    return Status::Error(strformat("%s is not a regular file", path.c_str()));
  }
  *fd = f;
  *size = static_cast<uint64_t>(st.st_size);
  return Status::Ok();
}

Status read_small_file(const std::string& path, uint64_t max_bytes, std::string* out) {
  int fd = -1;
  uint64_t size = 0;
  SURE_RETURN_IF_ERROR(open_regular(path, &fd, &size));
  if (size > max_bytes) {
    ::close(fd);
    return Status::Error(strformat("%s: %llu bytes, more than the %llu a file of this kind may have",
                                   path.c_str(), (unsigned long long)size, (unsigned long long)max_bytes));
  }
  out->assign(size, '\0');
  uint64_t got = 0;
  while (got < size) {
    const ssize_t n = ::read(fd, out->data() + got, size - got);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) break;
    got += static_cast<uint64_t>(n);
  }
  ::close(fd);
  if (got != size) return Status::Error(strformat("%s: read error or the file shrank", path.c_str()));
  return Status::Ok();
}

Status MappedFile::open(const std::string& path, MappedFile* out) {
  int fd = -1;
  MappedFile m;
  SURE_RETURN_IF_ERROR(open_regular(path, &fd, &m.size_));
  m.path_ = path;
  if (m.size_ > 0) {
    void* p = mmap(nullptr, m.size_, PROT_READ, MAP_PRIVATE, fd, 0);
    if (p == MAP_FAILED) {
      const int err = errno;
      ::close(fd);
      return Status::Error(strformat("cannot mmap %s: %s", path.c_str(), std::strerror(err)));
    }
    m.data_ = static_cast<const uint8_t*>(p);
  }
  ::close(fd);
  *out = std::move(m);
  return Status::Ok();
}

}  // namespace sure
