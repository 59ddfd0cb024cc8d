// Which streamed frames enter the LingBot-Map KV cache in `suremap run` and `suremap infer`
// (--kv-keyframe-interval auto|N):
//   N            every N-th frame after the scale frames (the session's interval rule)
//   auto, known length L   the official demo's rule: every ceil(L / 320)-th frame when L > 320, else every
//                          frame (RoPE was trained on 320 views; spec §2.4)
//   auto, live (unknown length)   adaptive, after the flow keyframing of LingBot-Map's gct_stream_window.py:
//                          a frame is kept when the mean pose-and-depth-induced flow of the previous frame
//                          to the last kept frame exceeded kFlowFraction of the width, or when kMaxGap frames
//                          have passed since the last kept one. The session decides a frame's caching before
//                          running it, so the flow is the previous frame's (one frame late, no rollback):
//                          at most every 2nd frame is kept on flow, at least every kMaxGap-th on the gap.
// Past the session's kept-frame budget the stream continues in a new session
// (runtime/stream/windowed_stream.h).
#pragma once

#include <Eigen/Geometry>
#include <string>
#include <vector>

#include "runtime/stream/session.h"
#include "surecore/camera.h"

namespace sure::app {

class KvKeyframer {
 public:
  static constexpr int kKeptTarget = 320;        // auto, known length: kept frames aimed at
  static constexpr int kMaxGap = 30;             // live: a kept frame at least every kMaxGap frames
  static constexpr double kFlowFraction = 0.05;  // live: flow threshold as a fraction of the width

  // interval: N ≥ 1, or 0 for auto; frames: the input's length, ≤ 0 when unknown (live).
  KvKeyframer(int interval, int frames);

  int session_interval() const { return interval_; }  // SessionOptions::keyframe_interval
  bool adaptive() const { return adaptive_; }
  const std::string& rule() const {
    return rule_;
  }  // report.json: "fixed", "auto: known length", "auto: adaptive (flow)"
  // The choice for the push of stream position `pos`.
  KeyframeChoice Next(int pos) const;
  // A frame's output (stream position, raw pose, intrinsics, depth), in stream order; kept: cached.
  void Observe(int pos, const Eigen::Isometry3d& world_T_cam, const core::Pinhole& K, int w, int h,
               const std::vector<float>& depth, bool kept);
  // The same from a stream's output (world_c2w, K, depth, keyframe) of a w × h frame.
  void Observe(const FrameOutput& fo, int w, int h);

 private:
  int interval_ = 1;
  bool adaptive_ = false;
  std::string rule_;
  double threshold_ = 0.0;  // live: the flow threshold [px]
  int last_kept_ = -1;
  bool last_was_kept_ = false;
  double last_flow_ = 0.0;  // the previous frame's mean flow to the last kept frame [px] (0 when unknown)
  Eigen::Isometry3d kept_pose_ = Eigen::Isometry3d::Identity();
  core::Pinhole kept_K_;
};

}  // namespace sure::app
