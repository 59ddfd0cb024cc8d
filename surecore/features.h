// Sparse image features for loop verification (§6): the relative pose of two keyframes from their image
// content, independent of the drifted estimate. ORB (Rublee et al., ICCV 2011) over an image pyramid:
// clang-format off
//   pyramid:   level 0 the image (up-sampled to min_working_width when narrower), level k resampled by
//              1 / scale_factor^k (bilinear after a box pre-filter), each level's share of max_features in
//              proportion to its area; positions are reported in the image's pixels;
//   detect:    per level, FAST-9 corners (9 contiguous pixels of the radius-3 circle all brighter than c + t or all
//              darker than c − t), score = the largest t for which the test still holds; 3 × 3 non-maximum
//              suppression; the strongest kept per cell of a grid × grid split (spread), then overall;
//   orient:    θ = atan2(m01, m10), intensity centroid of the radius-15 disc;
//   describe:  256 binary tests I(p_k) < I(q_k) on the binomially smoothed image, the point pairs (fixed,
//              seeded, inside radius 13) rotated by θ;
//   match:     Hamming distance; mutual nearest neighbours, best ≤ max_hamming and < ratio × second best.
// clang-format on
#pragma once

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <utility>
#include <vector>

#include "surecore/camera.h"
#include "surecore/config.h"

namespace sure::core {

using BinaryDescriptor = std::array<uint64_t, 4>;  // 256 bits

struct Features {
  int w = 0, h = 0;                 // size of the image they were found in
  std::vector<Eigen::Vector2f> xy;  // pixel centres
  std::vector<BinaryDescriptor> desc;
  size_t size() const { return xy.size(); }
};

Features ExtractFeatures(const GrayView& image, const FeatureConfig& config);

// Matches (index in a, index in b), in increasing a.
std::vector<std::pair<int, int>> MatchFeatures(const Features& a, const Features& b,
                                               const FeatureConfig& config);

// Grey (Rec. 601 luma) of an interleaved RGB image, box-averaged over step × step blocks: w/step × h/step.
std::vector<uint8_t> GrayFromRgb(const uint8_t* rgb, int w, int h, int step, int* out_w, int* out_h);

}  // namespace sure::core
