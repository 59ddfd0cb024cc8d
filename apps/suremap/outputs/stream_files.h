// The outputs a run writes as it streams, in work per frame that does not grow with the stream:
//
//   trajectory_raw.tum, frames.jsonl   appended: a raw pose never changes, nor a frame's timings
//   trajectory.tum, trajectory.kitti   corrected poses: a committed prefix (frames whose pose is settled, or
//                                      older than kMaxTail frames) stays as written; at a checkpoint the tail
//                                      after it is written again in place from the current poses (one
//                                      pwrite, then ftruncate), O(tail) bytes whatever the stream's length
//
// At a checkpoint every file holds one line per frame seen so far. Finish writes the corrected trajectory
// whole once more (a loop or a window may have moved committed frames), to NAME.tmp.PID then renamed.
#pragma once

#include <Eigen/Geometry>
#include <functional>
#include <string>
#include <vector>

#include "apps/suremap/outputs/outputs.h"

namespace sure::app {

// Each stream position's stamp, its frame number, kept as the positions from which number − position
// changes (frames dropped before them): a stream without dropped frames holds one entry.
class FrameStamps {
 public:
  void Add(int number);
  int size() const { return size_; }
  int Number(int position) const;  // positions past size(): the position itself
  double operator[](int position) const { return Number(position); }
  std::vector<double> All() const;

 private:
  std::vector<std::pair<int, int>> runs_;  // (first position, number − position), ascending
  int size_ = 0;
};

// A frame's pose, in frame order, and the poses of frames [from, n) handed to such a visitor.
using PoseVisit = std::function<void(int frame, const Eigen::Isometry3d& world_T_cam)>;
using PoseRange = std::function<void(int from, const PoseVisit& visit)>;

class StreamFiles {
 public:
  static constexpr int kMaxTail = 1000;  // frames a checkpoint writes again at most (besides new ones)

  explicit StreamFiles(const OutputDir* out) : out_(out) {}
  ~StreamFiles();
  StreamFiles(const StreamFiles&) = delete;
  StreamFiles& operator=(const StreamFiles&) = delete;

  // One frame's line of frames.jsonl (an encoded JSON object), written at the next checkpoint.
  void AddFrameLine(const std::string& json) { frame_lines_ += json + "\n"; }
  // Frames [0, n) streamed; frames [0, settled) have their final corrected pose; stamps[i] is frame i's.
  Status Checkpoint(int n, int settled, const PoseRange& full, const PoseRange& raw,
                    const FrameStamps& stamps);
  // The appended files up to frame n, then the corrected trajectory whole.
  Status Finish(int n, const PoseRange& full, const PoseRange& raw, const FrameStamps& stamps);

 private:
  struct File {
    int fd = -1;
    long long committed = 0;  // bytes of the committed prefix (the whole file for appended files)
  };
  struct Sink;  // a file written from an offset through a bounded buffer
  Status Open();
  Status Append(File* f, const char* rel, std::string* bytes);
  Status AppendNew(int n, const PoseRange& raw, const FrameStamps& stamps);
  // The corrected poses of frames [from, n) into both sinks; *commit_bytes: their positions at frame
  // `commit` (their ends when commit == n).
  Status WriteCorrected(int from, int commit, const PoseRange& full, const FrameStamps& stamps, Sink* tum,
                        Sink* kitti, long long commit_bytes[2]);
  Status WriteWhole(const PoseRange& full, const FrameStamps& stamps);

  const OutputDir* out_;
  bool open_ = false;
  File tum_, kitti_, raw_, jsonl_;
  int committed_ = 0;  // frames in the committed prefix of trajectory.tum / .kitti
  int raw_frames_ = 0;
  std::string frame_lines_;
};

}  // namespace sure::app
