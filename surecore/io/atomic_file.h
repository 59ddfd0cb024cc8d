// Whole-file reads and atomic writes: output goes to a temporary file beside the target, which is renamed
// over it only when everything was written, so a failure never leaves a half-written file behind.
#pragma once

#include <cstdint>
#include <cstdio>
#include <string>
#include <string_view>

#include "surecore/status.h"

namespace sure::core {

// Size limits of the readers' whole-file reads [bytes].
constexpr uint64_t kMaxFileBytes = uint64_t{1} << 30;  // binary inputs: images, PLY, PFM
constexpr uint64_t kMaxTextBytes = uint64_t{1} << 26;  // text inputs: g2o, TUM / KITTI, lists, JSON

// Bytes from a file, quoted in a message: printable ASCII as is, a backslash and every other byte as \xHH.
std::string Printable(std::string_view bytes);

// Every input file is opened by OpenRegularFile: without blocking (a FIFO never stalls open()) and only if it
// is a regular file; *size receives its size, the caller closes *fd. Errors name the path.
Status OpenRegularFile(const std::string& path, int* fd, uint64_t* size);
// Up to max_bytes from the start of the open file; *bytes holds what was read.
Status ReadPrefix(int fd, const std::string& path, uint64_t max_bytes, std::string* bytes);
// The whole file `path`, refused when it is larger than max_bytes.
Status ReadFileToString(const std::string& path, std::string* bytes, uint64_t max_bytes = kMaxFileBytes);
// path.tmp.PID: this process's temporary file of a write to path, so that concurrent writers never share one.
std::string TempPath(const std::string& path);
// Creates `tmp` exclusively (O_EXCL; a stale file of a dead process of the same pid is replaced) for writing.
std::FILE* CreateTemp(const std::string& tmp);
int CreateTempFd(const std::string& tmp);  // the same as a descriptor (-1 and errno on failure)
// Writes TempPath(path), then renames it onto path; on failure the temporary file is removed.
Status WriteFileAtomic(const std::string& path, const std::string& bytes);

// Called with TempPath(path) just before it is created (created = true) and once it is gone (false): the apps
// register it with their signal handler, which removes it if the process is interrupted in between.
using TempFileHook = void (*)(const std::string& tmp, bool created);
void SetTempFileHook(TempFileHook hook);

}  // namespace sure::core
