// "Streaming predictions" of a model watching the demo scene, with the errors such models make:
//   - a global scale error (Sim(3) alignment removes it);
//   - segment-wise scale drift of the translations: piecewise-constant log-scale levels with linear ramps,
//     while the depth keeps one scale (what the keyframe-window recalibration of §5 corrects);
//   - per-edge translation noise and a little rotation noise;
//   - the moving box leaking into the camera motion (the camera appears to move against it, in proportion
//     to the image fraction it covers);
//   - depth noise (per pixel and a low-frequency per-frame bias) and σ maps that flag the moving box
//     (log σ² = log(1 + |flow error|²)) and depth edges, as a trained uncertainty head would.
// Keyframe-window predictions come from the same scene: window-frame poses (relative to the window's first
// frame) at another global scale, with small noise.
#pragma once

#include <cstdint>
#include <random>
#include <vector>

#include "apps/suremap/common/stream_frame.h"
#include "apps/suremap/sim/demo_scene.h"

namespace sure::app {

struct DemoErrors {
  double global_scale = 0.8;          // stream depth and translation are this × metric
  double drift_log_amplitude = 0.35;  // segment levels of log(translation scale) uniform in ±this
  int segment_min = 70, segment_max = 130, ramp = 30;  // segment lengths and blend ramps [frames]
  double translation_noise = 0.06;   // per-edge noise, relative to the edge length (+ 0.5 mm)
  double rotation_noise_deg = 0.03;  // per-edge rotation noise (std, each axis)
  double moving_leak = 0.6;          // fraction of the moving box's motion × image fraction leaking in
  double depth_noise = 0.01;         // per-pixel relative depth noise (std)
  double depth_bias = 0.02;          // low-frequency relative depth bias amplitude per frame
  double window_scale = 1.25;        // window predictions: scale relative to the stream's global scale
  double window_translation_noise = 0.004;  // window pose noise [m, metric] per frame (std, each axis)
  double window_depth_noise = 0.01;         // window per-pixel relative depth noise
};

class DemoStream {
 public:
  DemoStream(const DemoScene& scene, const DemoErrors& err, uint32_t seed);
  // The next frame's prediction (frames come in order 0, 1, ...); `view` receives the exact rendering.
  void Next(StreamFrame* frame, DemoView* view);
  // A keyframe-window prediction over `frames` (already streamed or not).
  WindowPrediction Window(const std::vector<int>& frames, const std::string& name) const;
  double drift(int frame) const { return drift_[frame]; }  // translation scale factor of edge frame−1 → frame
  int next_frame() const { return next_; }

 private:
  const DemoScene& scene_;
  DemoErrors err_;
  mutable std::mt19937 rng_;
  std::vector<double> drift_;
  Eigen::Isometry3d raw_prev_ = Eigen::Isometry3d::Identity();
  int next_ = 0;
};

}  // namespace sure::app
