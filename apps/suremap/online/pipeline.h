// The application side of the SURE-Map loop shared by `run`, `correct` and `demo`: feeds every frame to the
// incremental surecore::Corrector, keeps what the outputs need (filtered camera-frame points for the map,
// the frame and window reports) and hands the per-stage trajectories (core::Stage) on from the Corrector.
//
// With cfg.loop.enabled the full trajectory is the Corrector's loop-closed one (Sim(3) PGO over the
// corrected chain); the raw / gn / scale stage trajectories never include loops.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <cstdio>
#include <deque>
#include <memory>
#include <string>
#include <vector>

#include "apps/suremap/common/stream_frame.h"
#include "apps/suremap/outputs/stream_files.h"
#include "surecore/config.h"
#include "surecore/corrector.h"
#include "surecore/filtering.h"

namespace sure::app {

struct WindowRecord {
  std::string name;
  int first = 0, last = 0, arrived_at = 0;  // window frames; the frame after which it was applied
  core::WindowReport report;
};

struct PipelineOptions {
  core::Config cfg;
  bool build_map = true;
  // Where the map's per-frame camera-frame points wait for the final poses: an unnamed file (O_TMPFILE) in
  // this folder (the output folder), else in the system's temporary folder. Never held in memory.
  std::string spill_dir;
  // The corrector's settled frames go to an unnamed file there too (core::Corrector::SpillSettled), so its
  // memory does not grow with the stream; without loop closure only.
  bool spill_chain = false;
};

class Pipeline {
 public:
  explicit Pipeline(const PipelineOptions& opt);

  // Streams the next frame (index = frames so far). Returns the Corrector's report (window request inside).
  const core::FrameReport& Push(const StreamFrame& f);
  void AddWindow(const WindowPrediction& w, int arrived_at);

  int frames() const { return frames_; }
  // The latest kMaxWindowRecords windows applied (report.json, report.html), and how many were applied.
  static constexpr size_t kMaxWindowRecords = 64;
  const std::deque<WindowRecord>& windows() const { return windows_; }
  int windows_applied() const { return windows_applied_; }
  std::vector<Eigen::Isometry3d> Trajectory(core::Stage s) const { return corrector_.StageTrajectory(s); }
  void ForEachPose(core::Stage s, int from, const core::Corrector::PoseVisitor& visit) const {
    corrector_.ForEachPose(s, from, visit);
  }
  // Frames [0, n) whose corrected pose a later window in stream order cannot change
  // (core::Corrector::SettledFrames).
  int SettledFrames() const { return corrector_.SettledFrames(); }
  // The first error of the corrector's spill file (PipelineOptions::spill_chain), naming it.
  core::Status chain_status() const { return corrector_.spill_status(); }
  int gn_edges_accepted() const { return gn_edges_accepted_; }
  int gn_edges_run() const { return gn_edges_run_; }
  int scale_anchors() const { return corrector_.anchors_accepted(); }
  int keyframes() const { return keyframes_; }
  // Loop closure (cfg.loop.enabled): every candidate / measurement and its outcome, the accepted count.
  std::vector<core::LoopRecord> loops() const { return corrector_.loops(); }
  int loops_accepted() const { return corrector_.loops_accepted(); }
  core::LoopRecord AddWindowLoop(const core::LoopWindow& w) { return corrector_.AddWindowLoop(w); }
  core::LoopRecord RejectLoop(int i, int j, const std::string& why) {
    return corrector_.RejectLoop(i, j, why);
  }
  const core::Corrector& corrector() const { return corrector_; }

  // Every map point of the full trajectory (world frame) in frame order, its colour (grey when the frame
  // carried no rgb). Reads the spill file; false (and *error) when it cannot be read back.
  bool ForEachMapPoint(const MapVisitor& visit, std::string* error) const;
  int64_t map_points() const { return map_points_; }

 private:
  void Spill(const std::vector<Eigen::Vector3f>& cam, const std::vector<int>& pixels, const StreamFrame& f);
  PipelineOptions opt_;
  core::Corrector corrector_;
  core::FrameReport last_;  // the latest frame's report; the counts below summarise all of them
  int frames_ = 0, gn_edges_run_ = 0, gn_edges_accepted_ = 0, keyframes_ = 0;
  std::deque<WindowRecord> windows_;
  int windows_applied_ = 0;
  // The map: per frame, its point count and the camera-frame points kept by Eq. (4) with their colours, in a
  // spill file.
  std::unique_ptr<std::FILE, int (*)(std::FILE*)> spill_{nullptr, &std::fclose};
  int64_t map_points_ = 0;
  bool spill_failed_ = false;
  std::vector<uint8_t> spill_buf_;
  core::FilterWorkspace filter_ws_;
};

// The loop list of report.json: [{"i", "j", "similarity", "accepted", "reason", "inliers"}], i and j as
// frame indices (stamps[position]).
std::string LoopListJson(const Pipeline& p, const FrameStamps& stamps);
// The parts of report.json every command shares: stage figures, anchors, windows, GN counts.
std::string PipelineJson(const Pipeline& p);

}  // namespace sure::app
