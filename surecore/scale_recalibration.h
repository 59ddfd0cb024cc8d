// Scale recalibration from a keyframe-window prediction (sure-map-method.md §5, Eqs. 9–11).
//
// clang-format off
//   η  (FitInverseDepthScale): ρ_stream ≈ η ρ_window over pixels valid in both maps (ρ = 1/depth), Huber IRLS;
//      window depths are η × stream depths, so window translations divided by η are in the stream-depth scale.
//   φ  (SegmentScaleCue): median over baselines k of median_i |c_w(i+k) − c_w(i)| / |c_s(i+k) − c_s(i)|
//      (camera centres; window ones already divided by η), with its acceptance test.
//   Per-edge factors (EdgeScaleFactors): anchors log φ^d at a frame position, linear in log-scale between
//      anchors, constant outside, edge 0 gets 1. The factor multiplies each raw relative translation.
// clang-format on
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "surecore/camera.h"
#include "surecore/config.h"

namespace sure::core {

struct InverseDepthFit {
  bool ok = false;
  double scale = 1.0;  // η, clamped to [scale_lo, scale_hi]
  int valid = 0;       // pixels used
  int iterations = 0;  // IRLS iterations run
  const char* reason = "";
};

struct ScaleWorkspace {
  std::vector<float> rho_s, rho_w, scratch;
  std::vector<uint32_t> keys;  // selection scratch (select.h)
};

// Fits η over n pairs of same-sized maps (stream[k], window[k]); a pair whose sizes differ is skipped.
InverseDepthFit FitInverseDepthScale(const DepthMap* stream, const DepthMap* window, int n,
                                     const ScaleConfig& cfg, ScaleWorkspace* ws);

struct ScaleCue {
  bool accepted = false;
  double phi = 1.0;      // median of the per-baseline medians
  double spread = 0.0;   // q75 / q25 of the per-baseline medians
  int observations = 0;  // ratios kept (0.25 < ratio < 4) over all baselines
  int baselines = 0;     // baselines with at least one kept ratio
  const char* reason = "";
};

// Camera centres of the window keyframes (divided by η) and of the raw stream at the same frames, n of each.
ScaleCue SegmentScaleCue(const Eigen::Vector3d* window_centres, const Eigen::Vector3d* stream_centres, int n,
                         const ScaleConfig& cfg);

struct ScaleAnchor {
  double frame = 0.0;      // position (frame index) the factor refers to
  double log_scale = 0.0;  // log of the applied factor φ^d
};

// factors[i − from] for edge i (frame i−1 → i), i in [from, n_frames); anchors sorted by frame. No anchors:
// all 1. An edge's factor depends only on the last anchor before it and the anchors from it on.
void EdgeScaleFactors(const std::vector<ScaleAnchor>& anchors, int n_frames, std::vector<double>* factors,
                      int from = 0);

// Linear-interpolation quantile (numpy's default) of v, q in [0, 1]; reorders v. Empty: 0. For the short
// per-window lists; the pixel arrays use select.h.
double Quantile(std::vector<double>* v, double q);

}  // namespace sure::core
