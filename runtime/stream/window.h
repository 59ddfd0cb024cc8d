// Full-attention window inference (spec §4, "Full attention over a keyframe window"): W frames with fresh
// state, exactly phase 1 with n = W — every global layer attends bidirectionally over all W·P tokens, the
// camera head is bidirectional, window frame 0 is the world frame and every frame carries the scale-token
// variant 0.
//
// run_window builds its own run state (a StreamingSession with n = W) on the shared, immutable Model, so it
// may run on another thread while a streaming session continues. Memory: W frames of KV plus activations for
// W·P tokens.
#pragma once

#include <vector>

#include "runtime/image/image.h"
#include "runtime/stream/session.h"

namespace sure {

struct WindowOptions {
  int threads = 1;
  Precision precision = Precision::fp32;  // must equal the model's
  bool keep_intermediates = false;
};

// frames: W ≥ 1 images of identical size (8-bit RGB). out: W FrameOutputs, index = position in `frames`.
Status run_window(const Model& model, const std::vector<const ImageU8*>& frames, const WindowOptions& options,
                  std::vector<FrameOutput>* out);

// The same on normalised model inputs [3, H, W] (preprocess.h to_model_input).
Status run_window_normalized(const Model& model, const std::vector<const float*>& frames, int height,
                             int width, const WindowOptions& options, std::vector<FrameOutput>* out);

}  // namespace sure
