#include "surecore/scale_recalibration.h"

#include <algorithm>
#include <cmath>

#include "surecore/lane_sums.h"
#include "surecore/select.h"

namespace sure::core {

double Quantile(std::vector<double>* v, double q) {
  if (v->empty()) return 0.0;
  const double pos = std::clamp(q, 0.0, 1.0) * static_cast<double>(v->size() - 1);
  const size_t k = static_cast<size_t>(std::floor(pos));
  std::nth_element(v->begin(), v->begin() + static_cast<long>(k), v->end());
  const double lo = (*v)[k];
  if (k + 1 >= v->size()) return lo;
  const double hi = *std::min_element(v->begin() + static_cast<long>(k) + 1, v->end());
  return lo + (pos - static_cast<double>(k)) * (hi - lo);
}

InverseDepthFit FitInverseDepthScale(const DepthMap* stream, const DepthMap* window, int n,
                                     const ScaleConfig& cfg, ScaleWorkspace* ws) {
  InverseDepthFit f;
  const int step = std::max(1, cfg.sample_stride);
  size_t capacity = 0;
  for (int k = 0; k < n; ++k)
    capacity += static_cast<size_t>((stream[k].w + step - 1) / step) * ((stream[k].h + step - 1) / step);
  ws->rho_s.resize(capacity);
  ws->rho_w.resize(capacity);
  float* const rho_s = ws->rho_s.data();
  float* const rho_w = ws->rho_w.data();
  size_t m = 0;
  for (int k = 0; k < n; ++k) {
    const DepthMap& s = stream[k];
    const DepthMap& w = window[k];
    if (s.empty() || w.empty() || s.w != w.w || s.h != w.h) continue;
    for (int y = 0; y < s.h; y += step)
      for (int x = 0; x < s.w; x += step) {
        const float ds = s.at(x, y), dw = w.at(x, y);
        if (!ValidDepth(ds, cfg.min_depth, cfg.max_depth) || !ValidDepth(dw, cfg.min_depth, cfg.max_depth))
          continue;
        rho_s[m] = 1.0f / ds;
        rho_w[m++] = 1.0f / dw;
      }
  }
  f.valid = static_cast<int>(m);
  if (f.valid < cfg.min_valid) {
    f.reason = "too few pixels valid in both the stream and the window depths";
    return f;
  }
  // s0 = median(clamp(ρ_s / ρ_w, 0.1, 10)).
  auto& tmp = ws->scratch;
  tmp.resize(m);
  const float clo = static_cast<float>(cfg.init_ratio_clamp_lo),
              chi = static_cast<float>(cfg.init_ratio_clamp_hi);
  for (size_t i = 0; i < m; ++i) tmp[i] = std::min(std::max(rho_s[i] / rho_w[i], clo), chi);
  double s = Quantile(tmp.data(), m, 0.5, &ws->keys);
  // Huber IRLS: δ = 70th percentile of |r|, w = 1 or δ/|r|, s = Σ w ρ_w ρ_s / Σ w ρ_w².
  for (int it = 0; it < cfg.irls_iterations; ++it) {
    const float sf = static_cast<float>(s);
    for (size_t i = 0; i < m; ++i) tmp[i] = std::abs(rho_s[i] - sf * rho_w[i]);
    const float delta = static_cast<float>(Quantile(tmp.data(), m, cfg.huber_quantile, &ws->keys));
    // Σ w ρ_w ρ_s and Σ w ρ_w² with w = 1 (r ≤ δ) or δ / r, r = |ρ_s − s ρ_w| in tmp (lane_sums.h).
    const float* r = tmp.data();
    double sums[2];
    LaneBlockSums(
        m,
        [&](size_t i, float(&acc)[2][8], size_t l) {
          const float w = r[i] > delta ? delta / r[i] : 1.0f;
          const float wr = w * rho_w[i];
          acc[0][l] += wr * rho_s[i];
          acc[1][l] += wr * rho_w[i];
        },
        sums);
    const double num = sums[0], den = sums[1];
    f.iterations = it + 1;
    if (!(den > 0.0)) break;
    const double s_new = std::clamp(num / den, cfg.scale_lo, cfg.scale_hi);
    const double rel = std::abs(s_new - s) / std::max(std::abs(s), 1e-12);
    s = s_new;
    if (rel < cfg.irls_rel_tol) break;
  }
  if (!std::isfinite(s)) {
    f.reason = "non-finite scale";
    return f;
  }
  f.scale = std::clamp(s, cfg.scale_lo, cfg.scale_hi);
  f.ok = true;
  f.reason = "ok";
  return f;
}

ScaleCue SegmentScaleCue(const Eigen::Vector3d* window_centres, const Eigen::Vector3d* stream_centres, int n,
                         const ScaleConfig& cfg) {
  ScaleCue c;
  std::vector<double> medians, ratios;  // ≤ 4 and ≤ n entries: small, per window (not per frame)
  for (int k : cfg.baselines) {
    if (k <= 0 || k >= n) continue;
    ratios.clear();
    for (int i = 0; i + k < n; ++i) {
      const double dw = (window_centres[i + k] - window_centres[i]).norm();
      const double ds = (stream_centres[i + k] - stream_centres[i]).norm();
      if (!(ds > 1e-12) || !std::isfinite(dw)) continue;
      const double r = dw / ds;
      if (r > cfg.ratio_lo && r < cfg.ratio_hi) ratios.push_back(r);
    }
    if (ratios.empty()) continue;
    c.observations += static_cast<int>(ratios.size());
    medians.push_back(Quantile(&ratios, 0.5));
  }
  c.baselines = static_cast<int>(medians.size());
  if (medians.empty()) {
    c.reason = "no baseline with a usable translation ratio";
    return c;
  }
  std::vector<double> tmp = medians;
  const double q25 = Quantile(&tmp, 0.25), q75 = Quantile(&tmp, 0.75);
  c.phi = Quantile(&medians, 0.5);
  c.spread = q25 > 0.0 ? q75 / q25 : 0.0;
  if (c.observations < cfg.min_observations) {
    c.reason = "too few translation-ratio observations";
    return c;
  }
  if (!(c.spread < cfg.max_spread) || !(c.phi > 0.0) || !std::isfinite(c.phi)) {
    c.reason = "per-baseline scale ratios disagree (spread too large)";
    return c;
  }
  c.accepted = true;
  c.reason = "accepted";
  return c;
}

void EdgeScaleFactors(const std::vector<ScaleAnchor>& anchors, int n_frames, std::vector<double>* factors,
                      int from) {
  from = std::max(0, from);
  factors->assign(std::max(0, n_frames - from), 1.0);
  if (anchors.empty()) return;
  size_t a = 0;
  for (int i = std::max(1, from); i < n_frames; ++i) {
    const double x = i;
    double l;
    if (x <= anchors.front().frame) {
      l = anchors.front().log_scale;
    } else if (x >= anchors.back().frame) {
      l = anchors.back().log_scale;
    } else {
      while (a + 1 < anchors.size() && anchors[a + 1].frame < x) ++a;
      const ScaleAnchor& p = anchors[a];
      const ScaleAnchor& q = anchors[a + 1];
      const double span = q.frame - p.frame;
      l = span > 0.0 ? p.log_scale + (x - p.frame) / span * (q.log_scale - p.log_scale) : q.log_scale;
    }
    (*factors)[i - from] = std::exp(l);
  }
}

}  // namespace sure::core
