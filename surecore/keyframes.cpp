#include "surecore/keyframes.h"

namespace sure::core {

KeyframeDecision KeyframeSelector::Update(int frame, const FlowStats* flow_to_last) {
  KeyframeDecision d;
  if (frame <= last_keyframe()) return d;  // out of order or repeated: ignored
  if (IsFixed(frame)) {
    d.fixed = true;
    keyframes_.push_back(frame);
    ++fixed_since_window_;
    const int n = cfg_.window_size;
    const bool enough = n > 0 && static_cast<int>(keyframes_.size()) >= n;
    if (enough && (!first_window_done_ || fixed_since_window_ >= cfg_.window_every)) {
      d.window_due = true;
      d.window.assign(keyframes_.end() - n, keyframes_.end());
      first_window_done_ = true;
      fixed_since_window_ = 0;
    }
    return d;
  }
  if (flow_to_last && flow_to_last->ok && flow_to_last->mean_flow > cfg_.max_mean_flow &&
      flow_to_last->overlap > cfg_.min_overlap) {
    const int mid = (last_keyframe() + frame) / 2;
    if (mid > last_keyframe() && mid < frame) {
      keyframes_.push_back(mid);
      d.midpoint = mid;
    }
  }
  return d;
}

}  // namespace sure::core
