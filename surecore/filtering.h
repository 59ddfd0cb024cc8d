// Dense-point filtering (Eq. 4, sure-map-method.md §3): back-project only pixels with a valid depth and a low
// scalar uncertainty σ_geo = sqrt(exp S^u + exp S^v). The official protocol drops the least confident
// `drop_fraction` of the valid pixels (percentile over the full-resolution valid mask), then samples with a
// stride.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "surecore/camera.h"
#include "surecore/config.h"

namespace sure::core {

struct FilterSummary {
  int valid = 0;            // pixels with a valid depth (full resolution)
  int kept = 0;             // points written (stride grid, confident)
  double sigma_cut = 0.0;   // σ_geo threshold applied (+inf when nothing is dropped by confidence)
  bool ok = false;          // at least one point kept
  const char* reason = "";  // why !ok
};

// Reusable scratch so repeated calls allocate nothing once warmed up.
struct FilterWorkspace {
  std::vector<float> sigma;    // σ_geo of the valid pixels, for the percentile
  std::vector<uint32_t> keys;  // selection scratch (select.h)
};

// Writes the kept points in the camera frame (and, if `pixels` is given, their pixel index y·w + x). Without
// an uncertainty map only depth validity and the stride apply. NaN σ counts as least confident.
FilterSummary FilterPoints(const DepthMap& depth, const SigmaMap& sigma, const Pinhole& K,
                           const FilterConfig& cfg, FilterWorkspace* ws, std::vector<Eigen::Vector3f>* points,
                           std::vector<int>* pixels = nullptr);

}  // namespace sure::core
