#include "surecore/chain_spill.h"

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdlib>
#include <cstring>

namespace sure::core {

namespace {

constexpr size_t kPoseDoubles = 16;
constexpr size_t kRecordBytes = ChainSpill::kStages * kPoseDoubles * sizeof(double);
constexpr int kChunkRecords = 256;  // records per read or write call

// An unnamed file in `dir`: O_TMPFILE, else a unique name removed at once. −1 when neither works.
int OpenUnnamed(const std::string& dir) {
#ifdef O_TMPFILE
  const int fd = ::open(dir.c_str(), O_TMPFILE | O_RDWR | O_CLOEXEC, 0600);
  if (fd >= 0) return fd;
#endif
  std::string path = dir + "/.sure-chain-XXXXXX";
  const int named = ::mkostemp(path.data(), O_CLOEXEC);
  if (named >= 0) ::unlink(path.c_str());
  return named;
}

std::string TempFolder() {
  const char* t = std::getenv("TMPDIR");
  return t && *t ? t : "/tmp";
}

}  // namespace

ChainSpill::~ChainSpill() {
  if (fd_ >= 0) ::close(fd_);
}

std::string ChainSpill::Named(const char* what) const {
  return std::string(what) + " the corrector's spill file (unnamed, in " + where_ +
         "): " + std::strerror(errno);
}

Status ChainSpill::Open(const std::string& dir) {
  for (const std::string& d : {dir, TempFolder()}) {
    if (d.empty()) continue;
    where_ = d;
    fd_ = OpenUnnamed(d);
    if (fd_ >= 0) return Status::Ok();
  }
  return Status::Error(Named("cannot create"));
}

Status ChainSpill::Append(const std::vector<Record>& records) {
  std::vector<double> buf;
  for (size_t r0 = 0; r0 < records.size(); r0 += kChunkRecords) {
    const size_t count = std::min<size_t>(kChunkRecords, records.size() - r0);
    buf.clear();
    for (size_t r = r0; r < r0 + count; ++r)
      for (const Eigen::Isometry3d& T : records[r]) buf.insert(buf.end(), T.data(), T.data() + kPoseDoubles);
    const char* bytes = reinterpret_cast<const char*>(buf.data());
    const off_t at = static_cast<off_t>(frames_ + r0) * static_cast<off_t>(kRecordBytes);
    for (size_t done = 0, size = count * kRecordBytes; done < size;) {
      const ssize_t w = ::pwrite(fd_, bytes + done, size - done, at + static_cast<off_t>(done));
      if (w < 0 && errno == EINTR) continue;
      if (w <= 0) return Status::Error(Named("cannot write"));
      done += static_cast<size_t>(w);
    }
  }
  frames_ += static_cast<int>(records.size());
  return Status::Ok();
}

Status ChainSpill::Read(int stage, int from, int to, const Visit& visit) const {
  std::vector<double> buf;
  for (int f0 = from; f0 < to; f0 += kChunkRecords) {
    const int count = std::min(kChunkRecords, to - f0);
    buf.resize(static_cast<size_t>(count) * kRecordBytes / sizeof(double));
    char* bytes = reinterpret_cast<char*>(buf.data());
    const off_t at = static_cast<off_t>(f0) * static_cast<off_t>(kRecordBytes);
    for (size_t done = 0, size = count * kRecordBytes; done < size;) {
      const ssize_t r = ::pread(fd_, bytes + done, size - done, at + static_cast<off_t>(done));
      if (r < 0 && errno == EINTR) continue;
      if (r < 0) return Status::Error(Named("cannot read"));
      if (r == 0) return Status::Error("the corrector's spill file (unnamed, in " + where_ + ") is short");
      done += static_cast<size_t>(r);
    }
    for (int k = 0; k < count; ++k) {
      Eigen::Isometry3d T;
      std::copy_n(buf.data() + (static_cast<size_t>(k) * kStages + stage) * kPoseDoubles, kPoseDoubles,
                  T.data());
      visit(f0 + k, T);
    }
  }
  return Status::Ok();
}

}  // namespace sure::core
