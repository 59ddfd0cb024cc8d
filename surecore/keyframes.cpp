#include "surecore/keyframes.h"

#include <algorithm>

namespace sure::core {

void KeyframeSelector::Add(int frame) {
  keyframes_.push_back(frame);
  const size_t keep = static_cast<size_t>(std::max(1, cfg_.window_size));
  if (keyframes_.size() > 2 * keep) keyframes_.erase(keyframes_.begin(), keyframes_.end() - keep);
}

KeyframeDecision KeyframeSelector::Update(int frame, const FlowStats* flow_to_last) {
  KeyframeDecision d;
  if (frame <= last_keyframe()) return d;  // out of order or repeated: ignored
  if (IsFixed(frame)) {
    d.fixed = true;
    Add(frame);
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
      Add(mid);
      d.midpoint = mid;
    }
  }
  return d;
}

}  // namespace sure::core
