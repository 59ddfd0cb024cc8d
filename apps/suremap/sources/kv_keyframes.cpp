#include "apps/suremap/sources/kv_keyframes.h"

#include <cmath>
#include <limits>

#include "surecore/induced_flow.h"

namespace sure::app {

KvKeyframer::KvKeyframer(int interval, int frames) {
  if (interval >= 1) {
    interval_ = interval;
  } else if (frames > 0) {
    interval_ = frames > kKeptTarget ? (frames + kKeptTarget - 1) / kKeptTarget : 1;
  } else {
    interval_ = 1;
    adaptive_ = true;
  }
  rule_ = interval >= 1 ? "fixed" : adaptive_ ? "auto: adaptive (flow, max gap 30)" : "auto: known length";
}

KeyframeChoice KvKeyframer::Next(int pos) const {
  if (!adaptive_) return KeyframeChoice::by_interval;
  if (last_kept_ < 0 || pos - last_kept_ >= kMaxGap) return KeyframeChoice::keep;
  return !last_was_kept_ && last_flow_ > threshold_ ? KeyframeChoice::keep : KeyframeChoice::skip;
}

void KvKeyframer::Observe(int pos, const Eigen::Isometry3d& world_T_cam, const core::Pinhole& K, int w, int h,
                          const std::vector<float>& depth, bool kept) {
  last_was_kept_ = kept;
  if (!adaptive_) return;
  threshold_ = kFlowFraction * w;
  if (kept) {
    last_kept_ = pos;
    kept_pose_ = world_T_cam;
    kept_K_ = K;
    last_flow_ = 0.0;
    return;
  }
  const core::DepthMap d{depth.data(), w, h, w};
  const core::FlowStats f = core::MeanInducedFlow(d, K, kept_K_, w, h, kept_pose_.inverse() * world_T_cam, 8,
                                                  1e-6, std::numeric_limits<double>::infinity(), 16);
  last_flow_ = f.ok && std::isfinite(f.mean_flow) ? f.mean_flow : 0.0;
}

void KvKeyframer::Observe(const FrameOutput& fo, int w, int h) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) T.linear()(r, c) = fo.world_c2w[4 * r + c];
    T.translation()[r] = fo.world_c2w[4 * r + 3];
  }
  Observe(fo.index, T, {fo.K[0], fo.K[4], fo.K[2], fo.K[5]}, w, h, fo.depth, fo.keyframe);
}

}  // namespace sure::app
