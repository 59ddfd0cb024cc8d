// The frame source of `suremap run`: images through the LingBot-Map streaming session
// (runtime/stream/session.h), σ from the model's uncertainty head, the depth-consistency proxy or none;
// keyframe windows and loop-verification windows by full-attention window inference (runtime/stream/window.h)
// on the shared, immutable Model, run on the runner's worker thread. Scale windows use the preprocessed
// images retained for the keyframes; loop windows re-read their (old) frames from disk, so no image is kept
// for loops.
#pragma once

#include <map>
#include <memory>
#include <string>
#include <vector>

#include "apps/suremap/frame_source.h"
#include "runtime/image/preprocess.h"
#include "runtime/network/model.h"
#include "runtime/stream/session.h"
#include "runtime/stream/window.h"

namespace sure::app {

enum class SigmaSource { head, consistency, none };

class BackboneSource : public FrameSource {
 public:
  // Preprocesses the first image and creates the session; a failed status is bad input.
  static Status Open(const Model& model, const std::string& model_path, std::vector<std::string> files,
                     const PreprocessOptions& pre, const SessionOptions& so, SigmaSource sigma,
                     std::unique_ptr<BackboneSource>* out);

  int frames() const override { return static_cast<int>(files_.size()); }
  int consumed() const override { return next_; }
  int width() const override { return session_->width(); }
  int height() const override { return session_->height(); }
  std::string uncertainty_source() const override;
  std::string input() const override { return model_path_; }
  std::string DescribeJson() const override;
  bool input_fault() const override { return input_fault_; }
  Status Next(std::vector<SourceFrame>* out, bool* done) override;

  WindowMode window_mode() const override { return WindowMode::worker; }
  bool runs_loop_windows() const override { return true; }
  WindowTask PrepareWindow(const WindowRequest& r) override;
  void Release(int before, const std::function<bool(int)>& keep) override;

 private:
  BackboneSource(const Model& model, const PreprocessOptions& pre) : model_(model), pre_(pre) {}
  SourceFrame Convert(FrameOutput& fo, double ms);

  const Model& model_;
  std::string model_path_;
  std::vector<std::string> files_;
  StreamPreprocessor pre_;
  SessionOptions so_;
  SigmaSource sigma_ = SigmaSource::none;
  std::unique_ptr<StreamingSession> session_;
  ImageU8 first_;
  int next_ = 0;  // next image to read
  bool input_fault_ = true;
  std::map<int, ImageU8> held_;  // preprocessed frames still needed (keyframes for windows)
  // The previous frame, for the consistency σ.
  std::vector<float> prev_depth_;
  core::Pinhole prev_K_;
  Eigen::Isometry3d prev_pose_ = Eigen::Isometry3d::Identity();
};

// A folder of .jpg/.jpeg/.png frames (sorted by name) or a text file listing one path per line (relative to
// the list's folder; '#' comments).
Status ListImages(const std::string& src, std::vector<std::string>* files);

}  // namespace sure::app
