#include "surecore/loop_closure.h"

#include <algorithm>
#include <cmath>

#include "surecore/eval/eval_ate.h"
#include "surecore/scale_recalibration.h"
#include "surecore/status.h"

namespace sure::core {
namespace {

Eigen::VectorXf normalized_or_empty(const Eigen::VectorXf& d) {
  if (d.size() == 0 || !d.allFinite()) return {};
  const float n = d.norm();
  if (!(n > 0)) return {};
  return d / n;
}

// Similarity fit y ≈ s R x + t of the columns `idx` of x, y (Umeyama with scale).
bool FitSim3(const Eigen::Matrix3Xd& x, const Eigen::Matrix3Xd& y, const std::vector<int>& idx, Sim3* T) {
  Eigen::Matrix3Xd a(3, idx.size()), b(3, idx.size());
  for (size_t k = 0; k < idx.size(); ++k) a.col(k) = x.col(idx[k]), b.col(k) = y.col(idx[k]);
  UmeyamaResult u;
  if (!UmeyamaAlignment(a, b, true, &u).ok()) return false;
  *T = Sim3(u.R, u.t, u.scale);
  return T->IsValid();
}

std::vector<int> Sim3Inliers(const Eigen::Matrix3Xd& x, const Eigen::Matrix3Xd& y, const Sim3& T,
                             double rel) {
  std::vector<int> in;
  for (int k = 0; k < int(x.cols()); ++k)
    if ((T * Eigen::Vector3d(x.col(k)) - y.col(k)).norm() <= rel * y(2, k)) in.push_back(k);
  return in;
}

// max(ρ, 1/ρ) − 1 for ρ = the measured relative scale over the estimated one.
double ScaleDisagreement(const Sim3& measured, const Sim3& estimate) {
  const double rho = measured.s / estimate.s;
  return std::max(rho, 1.0 / rho) - 1.0;
}

}  // namespace

std::vector<LoopCandidate> SelectCandidates(std::vector<LoopCandidate> c, const RetrievalConfig& cfg) {
  std::sort(c.begin(), c.end(), [](const LoopCandidate& a, const LoopCandidate& b) {
    return a.similarity != b.similarity ? a.similarity > b.similarity : a.match < b.match;
  });
  std::vector<LoopCandidate> kept;
  for (const LoopCandidate& x : c) {
    if (int(kept.size()) >= cfg.top_k) break;
    bool suppressed = false;
    for (const LoopCandidate& k : kept)
      suppressed = suppressed || std::abs(k.match - x.match) <= cfg.nms_radius;
    if (!suppressed) kept.push_back(x);
  }
  return kept;
}

KeyframeFeatures BackProjectFeatures(const Features& f, const DepthMap& depth, const Pinhole& K,
                                     double min_depth, double max_depth) {
  KeyframeFeatures out;
  out.features.w = f.w;
  out.features.h = f.h;
  if (depth.empty() || f.w <= 0) return out;
  const double r = double(depth.w) / f.w;
  for (size_t k = 0; k < f.size(); ++k) {
    const double u = (f.xy[k].x() + 0.5) * r - 0.5, v = (f.xy[k].y() + 0.5) * r - 0.5;
    const int x = int(std::lround(u)), y = int(std::lround(v));
    if (x < 0 || y < 0 || x >= depth.w || y >= depth.h) continue;
    const float z = depth.at(x, y);
    if (!ValidDepth(z, min_depth, max_depth)) continue;
    out.features.xy.push_back(f.xy[k]);
    out.features.desc.push_back(f.desc[k]);
    out.points.push_back(K.Unproject(u, v, z).cast<float>());
  }
  return out;
}

FeaturePose RelativePoseFromFeatures(int i, const KeyframeFeatures& fi, int j, const KeyframeFeatures& fj,
                                     const FeatureConfig& cfg) {
  FeaturePose res;
  const std::vector<std::pair<int, int>> m = MatchFeatures(fj.features, fi.features, cfg);
  res.matches = int(m.size());
  if (res.matches < cfg.min_inliers) {
    res.reason = strformat("too few feature matches (%d < %d)", res.matches, cfg.min_inliers);
    return res;
  }
  Eigen::Matrix3Xd x(3, m.size()), y(3, m.size());  // x: j's points, y: i's
  for (size_t k = 0; k < m.size(); ++k)
    x.col(k) = fj.points[m[k].first].cast<double>(), y.col(k) = fi.points[m[k].second].cast<double>();
  uint64_t state = 0x9e3779b97f4a7c15ull * uint64_t(i + 1) ^ uint64_t(j + 1) * 0xbf58476d1ce4e5b9ull;
  const auto draw = [&] {
    state ^= state << 13, state ^= state >> 7, state ^= state << 17;  // xorshift64
    return int(state % m.size());
  };
  const double smax = cfg.max_scale_ratio;
  const auto plausible = [smax](const Sim3& T) { return T.s >= 1.0 / smax && T.s <= smax; };
  std::vector<int> best;
  for (int it = 0; it < cfg.ransac_iterations; ++it) {
    const std::vector<int> sample = {draw(), draw(), draw()};
    if (sample[0] == sample[1] || sample[0] == sample[2] || sample[1] == sample[2]) continue;
    Sim3 T;
    if (!FitSim3(x, y, sample, &T) || !plausible(T)) continue;
    std::vector<int> in = Sim3Inliers(x, y, T, cfg.inlier_relative);
    if (in.size() > best.size()) best = std::move(in);
  }
  Sim3 T;
  if (best.size() >= 3 && FitSim3(x, y, best, &T)) best = Sim3Inliers(x, y, T, cfg.inlier_relative);
  res.inliers = int(best.size());
  if (res.inliers < cfg.min_inliers || res.inliers < cfg.min_inlier_ratio * res.matches) {
    res.reason =
        strformat("features support no single motion (%d inliers of %d matches)", res.inliers, res.matches);
    return res;
  }
  res.ok = FitSim3(x, y, best, &res.i_T_j) && plausible(res.i_T_j);
  if (!res.ok) res.reason = "degenerate feature inliers or implausible relative scale";
  return res;
}

double CosineSimilarity(const Eigen::VectorXf& a, const Eigen::VectorXf& b) {
  if (a.size() == 0 || a.size() != b.size()) return 0.0;
  const double na = a.norm(), nb = b.norm();
  if (!(na > 0) || !(nb > 0)) return 0.0;
  return double(a.dot(b)) / (na * nb);
}

std::vector<LoopCandidate> LoopRetriever::Query(int frame, const Eigen::VectorXf& descriptor) const {
  const Eigen::VectorXf q = normalized_or_empty(descriptor);
  std::vector<LoopCandidate> c;
  if (q.size() == 0) return c;
  for (size_t k = 0; k < frames_.size(); ++k) {
    if (frame - frames_[k] <= cfg_.min_gap || descriptors_[k].size() != q.size()) continue;
    const double s = double(q.dot(descriptors_[k]));
    if (s >= cfg_.min_similarity) c.push_back({frame, frames_[k], s});
  }
  return SelectCandidates(std::move(c), cfg_);
}

void LoopRetriever::Add(int frame, const Eigen::VectorXf& descriptor) {
  Eigen::VectorXf d = normalized_or_empty(descriptor);
  if (d.size() == 0) return;
  frames_.push_back(frame);
  descriptors_.push_back(std::move(d));
}

void LoopRetriever::Remove(int frame) {
  const auto it = std::lower_bound(frames_.begin(), frames_.end(), frame);
  if (it == frames_.end() || *it != frame) return;
  descriptors_.erase(descriptors_.begin() + (it - frames_.begin()));
  frames_.erase(it);
}

long long LoopRetriever::bytes() const {
  long long b = 0;
  for (const Eigen::VectorXf& d : descriptors_) b += static_cast<long long>(d.size()) * 4;
  return b;
}

std::vector<LoopCandidate> RetrieveLoops(const std::vector<Eigen::VectorXf>& descriptors,
                                         const RetrievalConfig& cfg) {
  LoopRetriever r(cfg);
  std::vector<LoopCandidate> all;
  for (int k = 0; k < int(descriptors.size()); ++k) {
    const std::vector<LoopCandidate> c = r.Query(k, descriptors[k]);
    all.insert(all.end(), c.begin(), c.end());
    r.Add(k, descriptors[k]);
  }
  std::sort(all.begin(), all.end(), [](const LoopCandidate& a, const LoopCandidate& b) {
    return a.similarity != b.similarity ? a.similarity > b.similarity
                                        : (a.query != b.query ? a.query < b.query : a.match < b.match);
  });
  std::vector<LoopCandidate> kept;
  for (const LoopCandidate& x : all) {
    bool suppressed = false;
    for (const LoopCandidate& k : kept)
      suppressed = suppressed || (std::abs(k.query - x.query) <= cfg.nms_radius &&
                                  std::abs(k.match - x.match) <= cfg.nms_radius);
    if (!suppressed) kept.push_back(x);
  }
  return kept;
}

Eigen::VectorXf ThumbnailDescriptor(const uint8_t* rgb, int w, int h, int size) {
  if (!rgb || w < size || h < size || size <= 0) return {};
  Eigen::VectorXf d = Eigen::VectorXf::Zero(size * size);
  for (int cy = 0; cy < size; ++cy)
    for (int cx = 0; cx < size; ++cx) {
      const int x0 = cx * w / size, x1 = (cx + 1) * w / size, y0 = cy * h / size, y1 = (cy + 1) * h / size;
      double sum = 0.0;
      for (int y = y0; y < y1; ++y)
        for (int x = x0; x < x1; ++x) {
          const uint8_t* p = rgb + (size_t(y) * w + x) * 3;
          sum += 0.299 * p[0] + 0.587 * p[1] + 0.114 * p[2];
        }
      d[cy * size + cx] = float(sum / double((x1 - x0) * (y1 - y0)));
    }
  d.array() -= d.mean();
  const float n = d.norm();
  if (!(n > 0)) return {};
  return d / n;
}

Eigen::VectorXf ColorHistogramDescriptor(const uint8_t* rgb, int w, int h, int bins, int grid) {
  if (!rgb || w < grid || h < grid || bins <= 0 || grid <= 0) return {};
  const int per_cell = bins * bins * bins;
  Eigen::VectorXf d = Eigen::VectorXf::Zero(per_cell * grid * grid);
  for (int y = 0; y < h; y += 2)
    for (int x = 0; x < w; x += 2) {
      const uint8_t* p = rgb + (size_t(y) * w + x) * 3;
      const int cell = (y * grid / h) * grid + (x * grid / w);
      const int bin = ((p[0] * bins) >> 8) * bins * bins + ((p[1] * bins) >> 8) * bins + ((p[2] * bins) >> 8);
      d[cell * per_cell + bin] += 1.0f;
    }
  d = d.array().sqrt();
  d.array() -= d.mean();
  const float n = d.norm();
  if (!(n > 0)) return {};
  return d / n;
}

LoopMeasurement MeasurementFromIcp(int i, int j, const IcpResult& icp) {
  LoopMeasurement m;
  m.i = i;
  m.j = j;
  m.i_T_j = Sim3(icp.target_T_source.linear(), icp.target_T_source.translation(), icp.scale);
  m.samples = icp.samples;
  m.inliers = icp.converged ? icp.inliers : 0;
  m.inlier_ratio = icp.inlier_ratio;
  m.rmse = icp.rmse;
  m.min_eigenvalue = icp.min_eigenvalue;
  return m;
}

WindowLoopResult MeasurementFromWindow(const WindowLoopInput& in, const ScaleConfig& scale, double rel_tol) {
  WindowLoopResult res;
  const DepthMap s_maps[2] = {in.stream_i, in.stream_j}, w_maps[2] = {in.window_i, in.window_j};
  for (int k = 0; k < 2; ++k)
    if (s_maps[k].empty() || w_maps[k].empty() || s_maps[k].w != w_maps[k].w || s_maps[k].h != w_maps[k].h) {
      res.reason = "window and stream depths of the loop ends missing or of different sizes";
      return res;
    }
  if (!in.window_T_i.matrix().allFinite() || !in.window_T_j.matrix().allFinite()) {
    res.reason = "non-finite window pose";
    return res;
  }
  ScaleWorkspace ws;
  const InverseDepthFit eta = FitInverseDepthScale(s_maps, w_maps, 2, scale, &ws);
  if (!eta.ok) {
    res.reason = std::string("window-vs-stream depth fit: ") + eta.reason;
    return res;
  }
  res.eta = eta.scale;
  Eigen::Isometry3d i_T_j = in.window_T_i.inverse() * in.window_T_j;
  i_T_j.translation() /= eta.scale;
  LoopMeasurement& m = res.measurement;
  m.i = in.i;
  m.j = in.j;
  m.i_T_j = Sim3(i_T_j);
  m.min_eigenvalue = 1.0;
  m.samples = in.window_j.w * in.window_j.h;
  int valid = 0;
  double sq = 0.0;
  const DepthMap& wj = in.window_j;
  const DepthMap& si = in.stream_i;
  for (int y = 0; y < wj.h; ++y)
    for (int x = 0; x < wj.w; ++x) {
      const double z = wj.at(x, y) / eta.scale;
      if (!ValidDepth(static_cast<float>(z), scale.min_depth, scale.max_depth)) continue;
      const Eigen::Vector3d p = i_T_j * in.K_j.Unproject(x, y, z);
      if (!(p.z() > 0)) continue;
      const Eigen::Vector2d uv = in.K_i.Project(p);
      // Bilinear lookup of i's stream depth (all four neighbours valid and within rel_tol of each other).
      const int u0 = static_cast<int>(std::floor(uv.x())), v0 = static_cast<int>(std::floor(uv.y()));
      if (u0 < 0 || v0 < 0 || u0 + 1 >= si.w || v0 + 1 >= si.h) continue;
      const float z00 = si.at(u0, v0), z10 = si.at(u0 + 1, v0), z01 = si.at(u0, v0 + 1),
                  z11 = si.at(u0 + 1, v0 + 1);
      bool ok = true;
      for (float zz : {z00, z10, z01, z11}) ok = ok && ValidDepth(zz, scale.min_depth, scale.max_depth);
      if (!ok) continue;
      const float lo = std::min({z00, z10, z01, z11}), hi = std::max({z00, z10, z01, z11});
      if (hi - lo > rel_tol * lo) continue;  // a depth edge: no reliable interpolation
      const double a = uv.x() - u0, b = uv.y() - v0;
      const double zs = (1 - b) * ((1 - a) * z00 + a * z10) + b * ((1 - a) * z01 + a * z11);
      ++valid;
      const double r = p.z() - zs;
      if (std::abs(r) > rel_tol * zs) continue;
      ++m.inliers;
      sq += r * r;
    }
  m.inlier_ratio = valid > 0 ? double(m.inliers) / valid : 0.0;
  m.rmse = m.inliers > 0 ? std::sqrt(sq / m.inliers) : 0.0;
  res.ok = true;
  return res;
}

LoopDecision VerifyLoop(const LoopMeasurement& m, const Sim3& i_T_j_estimate, const LoopVerifyConfig& cfg,
                        double path_length) {
  LoopDecision d;
  const bool finite = m.i_T_j.IsValid();
  const double jump = finite ? so3_log(i_T_j_estimate.R.transpose() * m.i_T_j.R).norm() : 0.0;
  if (!finite)
    d.reason = "non-finite measurement";
  else if (m.inliers < cfg.min_inlier_fraction * m.samples)
    d.reason =
        strformat("too few inliers (%d < %.3f of %d samples)", m.inliers, cfg.min_inlier_fraction, m.samples);
  else if (m.inlier_ratio < cfg.min_inlier_ratio)
    d.reason = strformat("inlier ratio %.3f < %.3f", m.inlier_ratio, cfg.min_inlier_ratio);
  else if (m.rmse > cfg.max_rmse)
    d.reason = strformat("inlier RMSE %.4f > %.4f", m.rmse, cfg.max_rmse);
  else if (m.min_eigenvalue < cfg.min_eigenvalue)
    d.reason =
        strformat("degenerate geometry (eigenvalue %.2e < %.2e)", m.min_eigenvalue, cfg.min_eigenvalue);
  else if (jump > cfg.max_rotation_jump)
    d.reason =
        strformat("rotation disagrees with the estimate by %.3f rad > %.3f", jump, cfg.max_rotation_jump);
  else if (const double dt = (m.i_T_j.t - i_T_j_estimate.t).norm(),
           bound =
               std::max(cfg.max_translation_jump, ScaleDisagreement(m.i_T_j, i_T_j_estimate) * path_length);
           dt > bound)
    d.reason = strformat("translation disagrees with the estimate by %.3f > %.3f", dt, bound);
  if (!d.reason.empty()) return d;
  d.accepted = true;
  d.reason = "accepted";
  const double w = cfg.weight_scale * std::sqrt(double(m.inliers) / cfg.weight_inlier_unit);
  d.edge = {m.i, m.j, m.i_T_j, IsotropicInformation(w)};
  return d;
}

}  // namespace sure::core
