// The frame source of `suremap demo`: the simulated streaming model watching the procedural room
// (demo_stream.h), with the exact poses as ground truth. Keyframe windows are simulated predictions computed
// on the streaming thread `latency` frames after the request, as if from a worker (WindowMode::deferred).
#pragma once

#include <string>
#include <vector>

#include "apps/suremap/online/frame_source.h"
#include "apps/suremap/sim/demo_scene.h"
#include "apps/suremap/sim/demo_stream.h"

namespace sure::app {

class DemoSource : public FrameSource {
 public:
  DemoSource(const DemoSceneOptions& so, const DemoErrors& err, uint32_t seed, int latency);

  int frames() const override { return scene_.options().frames; }
  int consumed() const override { return stream_.next_frame(); }
  int width() const override { return scene_.options().width; }
  int height() const override { return scene_.options().height; }
  std::string uncertainty_source() const override {
    return "simulated (log(1 + |flow error|^2) + depth edges)";
  }
  std::string input() const override { return "built-in scene"; }
  std::string DescribeJson() const override;
  Status Next(std::vector<SourceFrame>* out, bool* done) override;
  void RequestStop() override { stop_ = true; }

  WindowMode window_mode() const override { return WindowMode::deferred; }
  int window_latency() const override { return latency_; }
  WindowTask PrepareWindow(const WindowRequest& r) override;
  const core::Trajectory* ground_truth() const override { return &gt_; }

 private:
  DemoScene scene_;
  DemoStream stream_;
  uint32_t seed_;
  int latency_;
  bool stop_ = false;    // a signal: the next Next reports done
  core::Trajectory gt_;  // the exact poses, stamps = frame indices
};

}  // namespace sure::app
