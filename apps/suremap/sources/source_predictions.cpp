#include "apps/suremap/sources/source_predictions.h"

#include <algorithm>
#include <chrono>

#include "apps/suremap/common/json_builder.h"
#include "surecore/loop_closure.h"

namespace sure::app {

std::string PredictionsSource::DescribeJson() const {
  return Json()
      .str("predictions", p_.dir)
      .integer("windows_given", static_cast<int>(p_.windows.size()))
      .boolean("descriptors", p_.has_descriptors())
      .done();
}

Status PredictionsSource::Next(std::vector<SourceFrame>* out, bool* done) {
  const int k = next_;
  if (stop_ || k >= frames()) {
    *done = true;
    return Status::Ok();
  }
  const auto t0 = std::chrono::steady_clock::now();
  SourceFrame sf;
  sf.index = p_.frames[k];
  StreamFrame& f = sf.frame;
  SURE_RETURN_IF_ERROR(LoadFrame(p_, k, &f));
  if (consistency_on_) {
    consistency_.Next(f.depth, f.K, f.w, f.h, f.world_T_cam, &f.log_var_u);
    f.log_var_v = f.log_var_u;
  }
  if (histogram_every_ > 0 && f.descriptor.empty() && k % histogram_every_ == 0) {
    // Model-free retrieval: only fixed keyframes are queries / matches, so only they need a descriptor.
    const Eigen::VectorXf d = core::ColorHistogramDescriptor(f.rgb.data(), f.w, f.h);
    f.descriptor.assign(d.data(), d.data() + d.size());
  }
  sf.source_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  out->push_back(std::move(sf));
  *done = ++next_ >= frames();
  return Status::Ok();
}

// The windows whose last frame is the one at position k (or earlier: a window ending at a skipped frame),
// with the stream depth of every window frame, so that windows chosen by another system pair with the
// stream even where the corrector kept no keyframe depth.
Status PredictionsSource::DeliveredWindows(int k, std::vector<WindowPrediction>* out) {
  for (; next_window_ < p_.windows.size() && p_.windows[next_window_].frames.back() <= p_.frames[k];
       ++next_window_) {
    WindowPrediction w;
    SURE_RETURN_IF_ERROR(LoadWindow(p_, p_.windows[next_window_], &w));
    w.stream_depth.resize(w.frames.size());
    for (size_t j = 0; j < w.frames.size(); ++j) {  // global frame index -> stream position
      const int pos = static_cast<int>(std::lower_bound(p_.frames.begin(), p_.frames.end(), w.frames[j]) -
                                       p_.frames.begin());
      w.frames[j] = pos;
      SURE_RETURN_IF_ERROR(LoadDepth(p_.depth_files[pos], p_.meta, &w.stream_depth[j]));
    }
    out->push_back(std::move(w));
  }
  return Status::Ok();
}

}  // namespace sure::app
