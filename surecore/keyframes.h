// Keyframe selection and the window trigger (sure-map-method.md §5, sigma-head.md §3 "Motion check"):
// a fixed keyframe every `regular_interval` frames; between them, when the mean induced flow from the current
// frame to the last keyframe exceeds `max_mean_flow` while the in-image overlap is still above `min_overlap`,
// the midpoint frame (last + i) / 2 becomes a keyframe too. A window over the last `window_size` keyframes is
// due once that many exist, then every `window_every` fixed keyframes.
#pragma once

#include <vector>

#include "surecore/config.h"
#include "surecore/induced_flow.h"

namespace sure::core {

struct KeyframeDecision {
  bool fixed = false;  // frame i is a fixed keyframe
  int midpoint = -1;   // frame id added as a flow-triggered keyframe, or −1
  bool window_due = false;
  std::vector<int> window;  // when window_due: the frame ids of the last window_size keyframes, ascending
};

class KeyframeSelector {
 public:
  explicit KeyframeSelector(const KeyframeConfig& cfg) : cfg_(cfg) {}

  bool IsFixed(int frame) const { return cfg_.regular_interval > 0 && frame % cfg_.regular_interval == 0; }
  int last_keyframe() const { return keyframes_.empty() ? -1 : keyframes_.back(); }
  // True when frame i needs the motion check (a non-fixed frame after at least one keyframe).
  bool NeedsMotionCheck(int frame) const { return !IsFixed(frame) && last_keyframe() >= 0; }

  // Registers frame i (frames must come in increasing order). `flow_to_last` is the motion check against
  // last_keyframe() (nullptr when not evaluated); a failed check (!ok) adds nothing.
  KeyframeDecision Update(int frame, const FlowStats* flow_to_last);

  // The latest keyframes, ascending: at least the last window_size (older ones are forgotten).
  const std::vector<int>& keyframes() const { return keyframes_; }

 private:
  void Add(int frame);
  KeyframeConfig cfg_;
  std::vector<int> keyframes_;
  int fixed_since_window_ = 0;
  bool first_window_done_ = false;
};

}  // namespace sure::core
