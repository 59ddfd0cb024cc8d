#include "surecore/io/atomic_file.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstdio>
#include <cstring>

namespace sure::core {

Status OpenRegularFile(const std::string& path, int* fd, uint64_t* size) {
  const int f = ::open(path.c_str(), O_RDONLY | O_CLOEXEC | O_NONBLOCK);
  if (f < 0) return Status::Error(strformat("cannot open '%s': %s", path.c_str(), std::strerror(errno)));
  struct stat st;
  if (fstat(f, &st) != 0 || !S_ISREG(st.st_mode)) {
    ::close(f);
    return Status::Error(strformat("'%s' is not a regular file", path.c_str()));
  }
  *fd = f;
  *size = static_cast<uint64_t>(st.st_size);
  return Status::Ok();
}

Status ReadPrefix(int fd, const std::string& path, uint64_t max_bytes, std::string* bytes) {
  bytes->assign(max_bytes, '\0');
  uint64_t got = 0;
  while (got < max_bytes) {
    const ssize_t n = ::read(fd, bytes->data() + got, max_bytes - got);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) return Status::Error(strformat("error reading '%s': %s", path.c_str(), std::strerror(errno)));
    if (n == 0) break;
    got += static_cast<uint64_t>(n);
  }
  bytes->resize(got);
  return Status::Ok();
}

Status ReadFileToString(const std::string& path, std::string* bytes, uint64_t max_bytes) {
  int fd = -1;
  uint64_t size = 0;
  SURE_CORE_RETURN_IF_ERROR(OpenRegularFile(path, &fd, &size));
  Status st =
      size > max_bytes
          ? Status::Error(strformat("'%s': %llu bytes, more than the %llu a file of this kind may have",
                                    path.c_str(), (unsigned long long)size, (unsigned long long)max_bytes))
          : ReadPrefix(fd, path, size, bytes);
  ::close(fd);
  if (st.ok() && bytes->size() != size) st = Status::Error(strformat("'%s' shrank while read", path.c_str()));
  return st;
}

namespace {

std::atomic<TempFileHook> g_hook{nullptr};

// The temp file's lifetime, reported to the hook.
struct TempScope {
  explicit TempScope(const std::string& p) : path(p) {
    if (TempFileHook h = g_hook.load()) h(path, true);
  }
  ~TempScope() {
    if (TempFileHook h = g_hook.load()) h(path, false);
  }
  const std::string& path;
};

}  // namespace

void SetTempFileHook(TempFileHook hook) {
  g_hook.store(hook);
}

std::string Printable(std::string_view bytes) {
  std::string out;
  for (const char ch : bytes) {
    const auto c = static_cast<unsigned char>(ch);
    if (c >= 0x20 && c < 0x7f && c != '\\')
      out.push_back(ch);
    else
      out += strformat("\\x%02x", c);
  }
  return out;
}

std::string TempPath(const std::string& path) {
  return path + ".tmp." + std::to_string(::getpid());
}

int CreateTempFd(const std::string& tmp) {
  const auto create = [&] { return ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0644); };
  const int fd = create();
  if (fd < 0 && errno == EEXIST && ::unlink(tmp.c_str()) == 0) return create();  // a dead process's, same pid
  return fd;
}

std::FILE* CreateTemp(const std::string& tmp) {
  const int fd = CreateTempFd(tmp);
  if (fd < 0) return nullptr;
  std::FILE* f = ::fdopen(fd, "wb");
  if (!f) ::close(fd);
  return f;
}

Status WriteFileAtomic(const std::string& path, const std::string& bytes) {
  const std::string tmp = TempPath(path);
  const TempScope scope(tmp);
  std::FILE* f = CreateTemp(tmp);
  if (!f) return Status::Error(strformat("cannot create '%s': %s", tmp.c_str(), std::strerror(errno)));
  const bool written = std::fwrite(bytes.data(), 1, bytes.size(), f) == bytes.size();
  const bool closed = std::fclose(f) == 0;
  if (!written || !closed) {
    std::remove(tmp.c_str());
    return Status::Error(strformat("error writing '%s' (disk full?)", tmp.c_str()));
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    const std::string why = std::strerror(errno);
    std::remove(tmp.c_str());
    return Status::Error(strformat("cannot rename '%s' to '%s': %s", tmp.c_str(), path.c_str(), why.c_str()));
  }
  return Status::Ok();
}

}  // namespace sure::core
