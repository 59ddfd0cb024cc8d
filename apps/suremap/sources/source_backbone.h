// The frame source of `suremap run`: images (frame_reader.h: a folder, a list, a y4m file or stdin) through
// the LingBot-Map stream (runtime/stream/windowed_stream.h), σ from the model's uncertainty head, the
// depth-consistency proxy or none; keyframe windows and loop-verification windows by full-attention window
// inference (runtime/stream/window.h) on the shared, immutable Model, run on the runner's worker thread.
// Scale windows use the preprocessed images retained for the keyframes; loop windows re-read their (old)
// frames from the input (not possible for stdin: those loops are rejected), so no image is kept for loops.
// Which frames enter the KV cache: kv_keyframes.h. A live input (no known length) makes its sessions resident
// (SessionOptions::resident): the memory a full session holds is taken at its start.
//
// Past the kept-frame budget (SessionOptions::max_frames: run's --kv-max-frames, n + 320 by default, at most
// the 3D-RoPE table's 1024), the stream continues in a new session re-anchored on the last n kept frames and aligned by the official window alignment
// (runtime/stream/windowed_stream.h); each restart is in report.json (source.restarts).
#pragma once

#include <map>
#include <memory>
#include <string>
#include <vector>

#include "apps/suremap/online/frame_source.h"
#include "apps/suremap/outputs/stream_files.h"
#include "apps/suremap/sources/frame_reader.h"
#include "apps/suremap/sources/kv_keyframes.h"
#include "runtime/image/preprocess.h"
#include "runtime/network/model.h"
#include "runtime/stream/session.h"
#include "runtime/stream/window.h"
#include "runtime/stream/windowed_stream.h"
#include "surecore/camera.h"
#include "surecore/consistency_uncertainty.h"

namespace sure::app {

enum class SigmaSource { head, consistency, none };

class BackboneSource : public FrameSource {
 public:
  // Reads and preprocesses the first frame and creates the session; a failed status is bad input.
  // so.keyframe_interval 0: the automatic KV keyframe rule (kv_keyframes.h).
  static Status Open(const Model& model, const std::string& model_path, std::unique_ptr<FrameReader> reader,
                     const PreprocessOptions& pre, const SessionOptions& so, SigmaSource sigma,
                     std::unique_ptr<BackboneSource>* out);

  int frames() const override { return reader_->frames(); }
  int consumed() const override { return next_; }
  int width() const override { return stream_->width(); }
  int height() const override { return stream_->height(); }
  std::string uncertainty_source() const override;
  std::string input() const override { return model_path_; }
  std::string DescribeJson() const override;
  bool input_fault() const override { return input_fault_; }
  Status Next(std::vector<SourceFrame>* out, bool* done) override;
  Status end_status() const override { return end_status_; }
  void RequestStop() override;

  WindowMode window_mode() const override { return WindowMode::worker; }
  bool runs_loop_windows() const override { return true; }
  WindowTask PrepareWindow(const WindowRequest& r) override;
  void Release(int before, const std::function<bool(int)>& keep) override;

 private:
  BackboneSource(const Model& model, const PreprocessOptions& pre) : model_(model), pre_(pre) {}
  Status ReadFrame(ImageU8* img, bool* end);
  std::string RestartsJson() const;
  SourceFrame Convert(FrameOutput& fo, double ms);

  const Model& model_;
  std::string model_path_;
  std::unique_ptr<FrameReader> reader_;
  StreamPreprocessor pre_;
  SessionOptions so_;
  SigmaSource sigma_ = SigmaSource::none;
  KvKeyframer keyframer_{1, 0};
  std::unique_ptr<WindowedStream> stream_;
  ImageU8 first_;
  int first_number_ = 0;
  int next_ = 0;  // stream position of the next frame read
  bool input_fault_ = true;
  bool stopping_ = false;
  Status end_status_;    // the input ended with this error (the frames before it were streamed)
  FrameStamps numbers_;  // input number of every stream position (they differ once frames are dropped)
  std::map<int, ImageU8> held_;          // preprocessed frames still needed (keyframes for windows)
  core::ConsistencyStream consistency_;  // SigmaSource::consistency: the previous frame
};

}  // namespace sure::app
