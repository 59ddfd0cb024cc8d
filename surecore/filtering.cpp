#include "surecore/filtering.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "surecore/select.h"

namespace sure::core {

namespace {
// σ_geo (+inf when not finite) with a one-entry memo on (S^u, S^v): σ maps hold long runs of equal values
// (constant heads, saturated regions), where a compare replaces two exp and a sqrt. Same values as SigmaGeo.
struct SigmaOrInf {
  const SigmaMap& s;
  float su = 0.0f, sv = 0.0f, g = SigmaGeo(0.0f, 0.0f);
  float operator()(int x, int y) {
    const float a = s.su(x, y), b = s.sv(x, y);
    if (a != su || b != sv) {  // NaN never compares equal: recomputed
      su = a;
      sv = b;
      const float v = SigmaGeo(a, b);
      g = std::isfinite(v) ? v : std::numeric_limits<float>::infinity();
    }
    return g;
  }
};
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
  SigmaOrInf sigma_or_inf{sigma};
  if (use_sigma) ws->sigma.clear();
  for (int y = 0; y < depth.h; ++y) {
    for (int x = 0; x < depth.w; ++x) {
      if (!ValidDepth(depth.at(x, y), cfg.min_depth, cfg.max_depth)) continue;
      ++s.valid;
      if (use_sigma) ws->sigma.push_back(sigma_or_inf(x, y));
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
    cut = KthAndNextSmallest(v.data(), v.size(), k, &ws->keys).first;
  }
  if (use_sigma && cfg.max_sigma > 0.0) cut = std::min(cut, static_cast<float>(cfg.max_sigma));
  s.sigma_cut = cut;
  for (int y = 0; y < depth.h; y += cfg.stride) {
    for (int x = 0; x < depth.w; x += cfg.stride) {
      const float d = depth.at(x, y);
      if (!ValidDepth(d, cfg.min_depth, cfg.max_depth)) continue;
      if (use_sigma && !(sigma_or_inf(x, y) <= cut)) continue;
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
