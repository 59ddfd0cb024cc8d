// OUT/report.html of `run`, `correct` and `demo`: one self-contained page (no network, no other file) to look
// at before reading numbers:
//   - trajectory plots (SVG), top and side view in the trajectory's principal axes: raw, corrected and the
//     ground truth when known (then each estimate is Sim(3)-aligned to it, as the ATE is computed);
//   - the per-stage ATE table (with ground truth);
//   - a timeline of the stream: keyframe windows (accepted / rejected, when applied) and loop candidates
//     (arcs i → j, accepted / rejected);
//   - depth and uncertainty thumbnails of a few frames (PNG data URIs);
//   - a WebGL preview of a subsample of points.ply (drag to orbit, wheel to zoom).
#pragma once

#include <Eigen/Core>
#include <functional>
#include <string>
#include <utility>
#include <vector>

#include "apps/suremap/common/stream_frame.h"
#include "apps/suremap/outputs/outputs.h"
#include "surecore/io/trajectory_io.h"

namespace sure::app {

// Keeps depth and uncertainty thumbnails of a few frames of a stream of unknown length: every `stride`-th
// frame, the stride doubling whenever more than 8 are kept; the page shows up to 4 of them, evenly spread.
class ReportThumbnails {
 public:
  void Offer(int frame, const StreamFrame& f);
  struct Thumb {
    int frame = 0;
    std::string depth_png, sigma_png;  // sigma empty when the frame carried no log-variances
    float depth_lo = 0, depth_hi = 0;  // colour range of the depth thumbnail [depth units]
  };
  std::vector<Thumb> Pick(int count = 4) const;

 private:
  int stride_ = 1;
  std::vector<Thumb> kept_;
};

// A keyframe window and a loop candidate as the timeline shows them.
struct HtmlWindow {
  std::string name;
  int first = 0, last = 0, arrived_at = 0;  // window frames; the frame after which it was applied
  bool accepted = false;
  std::string reason;
};
struct HtmlLoop {
  int i = 0, j = 0;
  bool accepted = false;
  std::string reason;
};

struct HtmlReportInput {
  std::string command;  // "demo", "run", "correct"
  // The run: raw and corrected trajectories (every pose_stride-th frame's pose), windows, loops, counts and
  // the map.
  std::vector<Eigen::Isometry3d> raw, full;
  int pose_stride = 1;
  std::vector<HtmlWindow> windows;
  std::vector<HtmlLoop> loops;
  int frames = 0, gn_edges_run = 0, gn_edges_accepted = 0, loops_accepted = 0;
  int64_t map_points = 0;
  MapReader map;
  std::vector<std::pair<std::string, std::string>> facts;  // shown as a table at the top
  std::function<double(int)>
      stamp;  // a streamed frame's stamp (frame index or input stamp); empty: its position
  // Ground truth per streamed frame: (stream position, world_T_cam); empty when unknown.
  std::vector<std::pair<int, Eigen::Isometry3d>> gt;
  std::vector<std::pair<std::string, double>> ate;  // stage name → ATE-RMSE [m] (with ground truth)
  const ReportThumbnails* thumbnails = nullptr;
  int max_points = 30000;  // points of the WebGL preview (a stride subsample of the map)
};

// Ground truth matched to the stream by the ATE's association (evo's, 0.01 s; surecore/eval/eval_ate.h).
std::vector<std::pair<int, Eigen::Isometry3d>> MatchGroundTruth(const std::vector<double>& stamps,
                                                                const core::Trajectory& gt);

std::string BuildReportHtml(const HtmlReportInput& in);
// Writes OUT/report.html (atomic).
Status WriteReportHtml(const OutputDir& out, const HtmlReportInput& in);

}  // namespace sure::app
