#include "surecore/filtering.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace sure::core {

namespace {
float SigmaOrInf(const SigmaMap& s, int x, int y) {
  const float g = SigmaGeo(s.su(x, y), s.sv(x, y));
  return std::isfinite(g) ? g : std::numeric_limits<float>::infinity();
}
}  // namespace

FilterSummary FilterPoints(const DepthMap& depth, const SigmaMap& sigma, const Pinhole& K,
                           const FilterConfig& cfg, FilterWorkspace* ws, std::vector<Eigen::Vector3f>* points,
                           std::vector<int>* pixels) {
  FilterSummary s;
  points->clear();
  if (pixels) pixels->clear();
  if (depth.empty() || cfg.stride <= 0) {
    s.reason = "empty depth map or bad stride";
    return s;
  }
  const bool use_sigma = !sigma.empty();
  float cut = std::numeric_limits<float>::infinity();
  if (use_sigma) ws->sigma.clear();
  for (int y = 0; y < depth.h; ++y) {
    for (int x = 0; x < depth.w; ++x) {
      if (!ValidDepth(depth.at(x, y), cfg.min_depth, cfg.max_depth)) continue;
      ++s.valid;
      if (use_sigma) ws->sigma.push_back(SigmaOrInf(sigma, x, y));
    }
  }
  if (s.valid == 0) {
    s.reason = "no pixel with a valid depth";
    return s;
  }
  if (use_sigma && cfg.drop_fraction > 0.0) {
    // Keep the (1 − drop) most confident: σ at the (1 − drop) quantile is the cut (lower index, keep σ ≤
    // cut).
    auto& v = ws->sigma;
    const double q = std::clamp(1.0 - cfg.drop_fraction, 0.0, 1.0);
    const size_t k = std::min(v.size() - 1, static_cast<size_t>(std::floor(q * (v.size() - 1))));
    std::nth_element(v.begin(), v.begin() + static_cast<long>(k), v.end());
    cut = v[k];
  }
  if (use_sigma && cfg.max_sigma > 0.0) cut = std::min(cut, static_cast<float>(cfg.max_sigma));
  s.sigma_cut = cut;
  for (int y = 0; y < depth.h; y += cfg.stride) {
    for (int x = 0; x < depth.w; x += cfg.stride) {
      const float d = depth.at(x, y);
      if (!ValidDepth(d, cfg.min_depth, cfg.max_depth)) continue;
      if (use_sigma && !(SigmaOrInf(sigma, x, y) <= cut)) continue;
      points->push_back(K.Unproject(x, y, d).cast<float>());
      if (pixels) pixels->push_back(y * depth.w + x);
    }
  }
  s.kept = static_cast<int>(points->size());
  s.ok = s.kept > 0;
  if (!s.ok) s.reason = "every valid pixel was filtered out";
  return s;
}

}  // namespace sure::core
