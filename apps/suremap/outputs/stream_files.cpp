#include "apps/suremap/outputs/stream_files.h"

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <iterator>

#include "apps/signals.h"
#include "runtime/format/json.h"
#include "surecore/io/atomic_file.h"
#include "surecore/io/trajectory_io.h"

namespace sure::app {

namespace {

constexpr size_t kChunk = 1 << 16;  // a sink's buffer is written out past this

}  // namespace

void FrameStamps::Add(int number) {
  if (runs_.empty() || runs_.back().second != number - size_) runs_.emplace_back(size_, number - size_);
  ++size_;
}

int FrameStamps::Number(int position) const {
  if (position >= size_) return position;
  const auto run = std::upper_bound(runs_.begin(), runs_.end(), position,
                                    [](int p, const std::pair<int, int>& r) { return p < r.first; });
  return position + std::prev(run)->second;
}

std::vector<double> FrameStamps::All() const {
  std::vector<double> out(size_);
  for (int k = 0; k < size_; ++k) out[k] = (*this)[k];
  return out;
}

struct StreamFiles::Sink {
  int fd = -1;
  long long pos = 0;  // file offset of buf's first byte
  std::string buf, path;
  bool failed = false;

  long long end() const { return pos + static_cast<long long>(buf.size()); }
  void Flush() {
    for (size_t done = 0; !failed && done < buf.size();) {
      const ssize_t w =
          ::pwrite(fd, buf.data() + done, buf.size() - done, pos + static_cast<long long>(done));
      if (w < 0 && errno == EINTR) continue;
      failed = w <= 0;
      done += w > 0 ? static_cast<size_t>(w) : 0;
    }
    pos += static_cast<long long>(buf.size());
    buf.clear();
  }
  Status Close(bool truncate) {
    Flush();
    if (!failed && truncate) failed = ::ftruncate(fd, pos) != 0;
    return failed ? Status::Error("cannot write " + path + ": " + std::strerror(errno)) : Status::Ok();
  }
};

StreamFiles::~StreamFiles() {
  for (File* f : {&tum_, &kitti_, &raw_, &jsonl_})
    if (f->fd >= 0) ::close(f->fd);
}

Status StreamFiles::Open() {
  const std::pair<File*, const char*> files[] = {{&tum_, "trajectory.tum"},
                                                 {&kitti_, "trajectory.kitti"},
                                                 {&raw_, "trajectory_raw.tum"},
                                                 {&jsonl_, "frames.jsonl"}};
  for (const auto& [f, rel] : files) {
    const std::string path = out_->Path(rel);
    f->fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
    if (f->fd < 0) return Status::Error("cannot write " + path + ": " + std::strerror(errno));
  }
  open_ = true;
  return Status::Ok();
}

Status StreamFiles::Append(File* f, const char* rel, std::string* bytes) {
  Sink s{f->fd, f->committed, std::move(*bytes), out_->dir() + "/" + rel};
  SURE_RETURN_IF_ERROR(s.Close(false));
  f->committed = s.pos;
  bytes->clear();
  return Status::Ok();
}

// The raw poses and frames.jsonl lines of the frames since the last call.
Status StreamFiles::AppendNew(int n, const PoseRange& raw, const FrameStamps& stamps) {
  if (!open_) SURE_RETURN_IF_ERROR(Open());
  std::string raw_text;
  raw(raw_frames_, [&](int i, const Eigen::Isometry3d& T) { raw_text += TumLine(stamps[i], T); });
  SURE_RETURN_IF_ERROR(Append(&raw_, "trajectory_raw.tum", &raw_text));
  raw_frames_ = n;
  return Append(&jsonl_, "frames.jsonl", &frame_lines_);
}

Status StreamFiles::WriteCorrected(int from, int commit, const PoseRange& full, const FrameStamps& stamps,
                                   Sink* tum, Sink* kitti, long long commit_bytes[2]) {
  commit_bytes[0] = commit_bytes[1] = -1;
  full(from, [&](int i, const Eigen::Isometry3d& T) {
    if (i == commit) commit_bytes[0] = tum->end(), commit_bytes[1] = kitti->end();
    tum->buf += TumLine(stamps[i], T);
    kitti->buf += core::KittiLine(T);
    if (tum->buf.size() > kChunk) tum->Flush();
    if (kitti->buf.size() > kChunk) kitti->Flush();
  });
  if (commit_bytes[0] < 0) commit_bytes[0] = tum->end(), commit_bytes[1] = kitti->end();
  SURE_RETURN_IF_ERROR(tum->Close(true));
  return kitti->Close(true);
}

Status StreamFiles::Checkpoint(int n, int settled, const PoseRange& full, const PoseRange& raw,
                               const FrameStamps& stamps) {
  SURE_RETURN_IF_ERROR(AppendNew(n, raw, stamps));
  // The tail after the committed prefix; the new prefix ends at the settled frames (at least n − kMaxTail).
  const int commit = std::max(committed_, std::min(n, std::max(settled, n - kMaxTail)));
  Sink tum{tum_.fd, tum_.committed, {}, out_->dir() + "/trajectory.tum"};
  Sink kitti{kitti_.fd, kitti_.committed, {}, out_->dir() + "/trajectory.kitti"};
  long long at[2];
  SURE_RETURN_IF_ERROR(WriteCorrected(committed_, commit, full, stamps, &tum, &kitti, at));
  tum_.committed = at[0];
  kitti_.committed = at[1];
  committed_ = commit;
  return Status::Ok();
}

// trajectory.tum and .kitti from frame 0 into their temporary files (core::TempPath), renamed over the
// streamed files.
Status StreamFiles::WriteWhole(const PoseRange& full, const FrameStamps& stamps) {
  Sink sinks[2];
  const char* rels[2] = {"trajectory.tum", "trajectory.kitti"};
  Status st;
  for (int k = 0; k < 2 && st.ok(); ++k) {
    sinks[k].path = core::TempPath(out_->Path(rels[k]));
    cli::register_temp(sinks[k].path);
    sinks[k].fd = core::CreateTempFd(sinks[k].path);
    if (sinks[k].fd < 0) st = Status::Error("cannot write " + sinks[k].path + ": " + std::strerror(errno));
  }
  long long at[2];
  if (st.ok()) st = WriteCorrected(0, 0, full, stamps, &sinks[0], &sinks[1], at);
  for (int k = 0; k < 2; ++k) {
    if (sinks[k].fd >= 0 && ::close(sinks[k].fd) != 0 && st.ok())
      st = Status::Error("cannot write " + sinks[k].path + ": " + std::strerror(errno));
    const std::string path = out_->Path(rels[k]);
    if (st.ok() && std::rename(sinks[k].path.c_str(), path.c_str()) != 0)
      st = Status::Error("cannot write " + path + ": " + std::strerror(errno));
    if (!st.ok()) std::remove(sinks[k].path.c_str());
    cli::unregister_temp(sinks[k].path);
  }
  return st;
}

Status StreamFiles::Finish(int n, const PoseRange& full, const PoseRange& raw, const FrameStamps& stamps) {
  SURE_RETURN_IF_ERROR(AppendNew(n, raw, stamps));
  return WriteWhole(full, stamps);
}

}  // namespace sure::app
