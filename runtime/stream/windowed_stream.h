// A stream without a kept-frame limit: successive StreamingSessions (session.h), as LingBot-Map's windowed
// mode does (gct_stream_window.py, --mode windowed). `suremap run`, `suremap infer` and the tests share it.
//
//   std::unique_ptr<WindowedStream> s;   WindowedStream::create(model, H, W, options, &s);
//   for each frame: s->push(image, &outputs, kf);   // frame outputs in stream order, index = stream position
//   s->finish(&outputs);
//
// Within the first options.max_frames kept frames it is the one session. When a frame that would be kept finds
// the session full, a new session starts, re-anchored on the last n kept frames (n = scale_frames: its phase 1
// runs them again as its scale frames), and its segment is aligned to the stream by the Sim(3) of the
// official window alignment over that overlap: R = R_a R_bᵀ and t = c_a − s R c_b at the latest overlap frame
// (a: the stream's pose, b: the new session's), s = median(depth_a / depth_b) over every overlap pixel
// (clamped to [1e-3, 1e3]). The new session's outputs are then mapped by (s, R, t): world_c2w (and c2w, its
// rounding) gets rotation R·R_b and centre s·R·c + t, depth becomes s·depth; pose_enc and pose_enc_iters stay
// the session's own. Its outputs for the overlap frames only serve the alignment (the stream already emitted
// them). What it keeps besides the session: the last n kept frames (image, aligned pose, depth), the images of
// kept frames whose outputs are still to come (phase 1) and one entry per restart.
#pragma once

#include <array>
#include <deque>
#include <memory>
#include <vector>

#include "runtime/stream/session.h"

namespace sure {

struct StreamRestart {
  int at = 0;                // the stream position of the first frame the new session emits
  int kept_before = 0;       // frames the previous session kept
  std::vector<int> overlap;  // the re-anchoring frames (stream positions)
  double scale = 1.0;        // s of the alignment
};

class WindowedStream {
 public:
  // options.max_frames must exceed options.scale_frames (a restart re-runs n kept frames).
  static Status create(const Model& model, int height, int width, const SessionOptions& options,
                       std::unique_ptr<WindowedStream>* out);

  // One frame (8-bit RGB, height × width); kf as for StreamingSession::push.
  Status push(const ImageU8& frame, std::vector<FrameOutput>* out,
              KeyframeChoice kf = KeyframeChoice::by_interval);
  // End of stream: the frames the session still holds.
  Status finish(std::vector<FrameOutput>* out);

  bool model_fault() const { return session_->model_fault(); }
  int height() const { return session_->height(); }
  int width() const { return session_->width(); }
  int frames_pushed() const { return pushed_; }
  int kept_frames() const { return session_->kept_frames(); }  // in the current session
  int64_t memory_bytes() const { return session_->memory_bytes(); }
  int64_t kv_cache_bytes() const { return session_->kv_cache_bytes(); }
  const SessionOptions& options() const { return opt_; }
  const std::vector<StreamRestart>& restarts() const { return restarts_; }

 private:
  using Pose = std::array<double, 12>;  // [3, 4] camera-to-world, row-major
  struct Anchor {                       // a kept frame: a restart's overlap candidate
    int pos = 0;
    ImageU8 img;
    Pose c2w{};
    std::vector<float> depth;
  };
  struct Sim3 {
    double s = 1.0;
    std::array<double, 9> R{1, 0, 0, 0, 1, 0, 0, 0, 1};
    std::array<double, 3> t{};
  };
  WindowedStream(const Model& model, const SessionOptions& options) : m_(model), opt_(options) {}
  Status restart(std::vector<FrameOutput>* outs);
  void collect(std::vector<FrameOutput>* outs, std::vector<FrameOutput>* out);
  void add_overlap(FrameOutput&& fo);
  void map_to_stream(FrameOutput* fo) const;

  const Model& m_;
  SessionOptions opt_;
  std::unique_ptr<StreamingSession> session_;
  int pushed_ = 0;
  int seg_base_ = 0, seg_overlap_ = 0;  // the segment's first emitted stream position, its overlap frames
  std::deque<std::pair<int, ImageU8>> pending_;  // kept frames pushed whose outputs are still to come
  std::deque<Anchor> anchors_;                   // the last n kept frames, as emitted
  std::vector<FrameOutput> overlap_out_;         // the new session's outputs for the overlap
  Sim3 seg_;                                     // the current segment's alignment
  std::vector<StreamRestart> restarts_;
};

}  // namespace sure
