// The frame source of `suremap correct`: predictions exported by any model (predictions_io.h layout), frame
// by frame as if they were streaming. The folder's keyframe-window predictions are delivered when their last
// frame has been streamed (the corrector's own window requests are not answered: nothing could run them).
// For loop retrieval without DIR/descriptors, the fixed keyframes get the model-free colour histogram of
// their image.
#pragma once

#include <string>
#include <vector>

#include "apps/suremap/online/frame_source.h"
#include "apps/suremap/sources/predictions_io.h"
#include "surecore/consistency_uncertainty.h"

namespace sure::app {

class PredictionsSource : public FrameSource {
 public:
  // histogram_every > 0: frames at positions k % histogram_every == 0 without a descriptor file get the
  // colour histogram of their image as descriptor. consistency: σ from the depth-reprojection residuals
  // against the previous frame (surecore/consistency_uncertainty.h) instead of DIR/sigma.
  PredictionsSource(const PredictionsDir& pred, int histogram_every, bool consistency = false)
      : p_(pred), histogram_every_(histogram_every), consistency_on_(consistency) {}

  int frames() const override { return static_cast<int>(p_.frames.size()); }
  int consumed() const override { return next_; }
  int width() const override { return p_.meta.width; }
  int height() const override { return p_.meta.height; }
  std::string uncertainty_source() const override {
    return consistency_on_  ? "consistency (depth-reprojection residuals)"
           : p_.has_sigma() ? "predictions (sigma/*.pfm)"
                            : "none (unit weights)";
  }
  std::string input() const override { return p_.dir; }
  std::string DescribeJson() const override;
  Status Next(std::vector<SourceFrame>* out, bool* done) override;
  void RequestStop() override { stop_ = true; }
  Status DeliveredWindows(int k, std::vector<WindowPrediction>* out) override;

 private:
  const PredictionsDir& p_;
  int histogram_every_ = 0;
  bool consistency_on_ = false;
  core::ConsistencyStream consistency_;
  int next_ = 0;
  size_t next_window_ = 0;
  bool stop_ = false;  // a signal: the next Next reports done
};

}  // namespace sure::app
