// The output folder of `run`, `correct` and `demo`:
//   trajectory.tum, trajectory.kitti   corrected c2w poses (TUM stamps = frame index, or the input's stamps)
//   trajectory_raw.tum                 the backbone's (or the input's) raw poses
//   frames.jsonl                       one JSON object per frame: {frame, source_ms, correction_ms}
//   points.ply                         filtered (Eq. 4), coloured, binary little-endian
//   depth/%06d.png                     16-bit depth, value / 1000 = metres (0 invalid)   with --save-depth
//   uncertainty/%06d.png               σ_geo colour-mapped (blue 0.5 px … red 20 px, log scale)  with
//                                      --save-uncertainty
//   report.json                        timings, stage figures, anchors, accepted edges, versions
// Every file is written to NAME.tmp.PID and renamed, so a file either is complete or does not exist, but
// for the files written as the stream goes (the trajectories and frames.jsonl, stream_files.h), which hold one
// line per frame seen at every checkpoint, so an interrupted run leaves valid (shorter) files.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <set>
#include <string>
#include <vector>

#include "apps/suremap/common/stream_frame.h"
#include "runtime/format/status.h"

namespace sure::app {

// The failure rule of `run`, `correct` and `demo`: every input (frame list headers, predictions, ground
// truth, model) is checked before the first write; a failure after that removes every file the command wrote
// (RemoveWritten), so OUT never holds outputs that look complete but are not. A stream that turns out
// malformed mid-stream is not such a failure: it ends like its end, its good frames' outputs complete
// (online/runner.h).
class OutputDir {
 public:
  OutputDir() = default;
  ~OutputDir();
  OutputDir(const OutputDir&) = delete;
  OutputDir& operator=(const OutputDir&) = delete;
  // Creates `dir` (and parents) and checks that it is writable. A non-empty existing folder is an error
  // unless `overwrite`, which first removes what these commands own there (OwnedNames and their
  // NAME.tmp.PID files, depth/ and uncertainty/ maps), so no stale output of an earlier run survives.
  // While the object lives, the folder is locked: another run opening it is refused.
  Status Open(const std::string& dir, bool overwrite);
  const std::string& dir() const { return dir_; }
  // dir/rel, its sub-folders created (for surecore's atomic writers); the file counts as written.
  std::string Path(const std::string& rel) const;
  // Atomic write of dir/rel (sub-folders created).
  Status Write(const std::string& rel, const std::string& bytes) const;
  // Removes every file written through this object (and the sub-folders it created, when empty).
  void RemoveWritten() const;

 private:
  Status Lock(const std::string& dir);
  std::string dir_;
  int lock_fd_ = -1;                       // the folder, flock'ed
  mutable std::set<std::string> written_;  // relative paths
};

// The top-level files the online commands write into OUT.
const std::vector<std::string>& OwnedNames();

// The TUM line of one c2w pose: "stamp tx ty tz qx qy qz qw" ("%.6f" stamp, "%.9f" values).
std::string TumLine(double stamp, const Eigen::Isometry3d& world_T_cam);
// TUM file of c2w poses, one TumLine each (no header), stamp i = stamps[i] (the frame index where `stamps`
// is shorter), atomic.
Status WriteTum(const OutputDir& out, const std::string& rel, const std::vector<double>& stamps,
                const std::vector<Eigen::Isometry3d>& world_T_cam);
// points.ply of the `points` points that `map` visits, streamed (the map is never held whole).
Status WritePointCloud(const OutputDir& out, int64_t points, const MapReader& map);
// depth/%06d.png and uncertainty/%06d.png of one frame.
Status WriteDepthPng(const OutputDir& out, int frame, int w, int h, const std::vector<float>& depth);
Status WriteUncertaintyPng(const OutputDir& out, int frame, int w, int h, const std::vector<float>& log_var_u,
                           const std::vector<float>& log_var_v);
// The colour map of uncertainty/%06d.png as 8-bit RGB (h·w·3), and an 8-bit RGB PNG encoder.
std::vector<uint8_t> UncertaintyRgb(int w, int h, const std::vector<float>& log_var_u,
                                    const std::vector<float>& log_var_v);
std::string EncodePngRgb(int w, int h, const std::vector<uint8_t>& rgb);

// Peak resident memory of this process [bytes] (VmHWM), 0 when unknown.
long long PeakRssBytes();

}  // namespace sure::app
