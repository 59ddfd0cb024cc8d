#include "surecore/translation_gn.h"

#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>

namespace sure::core {

namespace {

constexpr int kSrc = 8;  // floats per source pixel in GNWorkspace::src
constexpr int kRes = 6;  // floats per source pixel in GNWorkspace::res

float Median(std::vector<float>* v) {
  if (v->empty()) return 0.0f;
  const size_t k = v->size() / 2;
  std::nth_element(v->begin(), v->begin() + static_cast<long>(k), v->end());
  float m = (*v)[k];
  if (v->size() % 2 == 0) m = 0.5f * (m + *std::max_element(v->begin(), v->begin() + static_cast<long>(k)));
  return m;
}

// Bilinear sample (align_corners: pixel coordinates, zero padding) of the prev depth and normals.
struct Sample {
  float depth, nx, ny, nz;
};
inline Sample SampleBilinear(const DepthMap& d, const float* normals, float u, float v) {
  const int x0 = static_cast<int>(std::floor(u)), y0 = static_cast<int>(std::floor(v));
  const float ax = u - x0, ay = v - y0;
  Sample s{0, 0, 0, 0};
  const float wts[4] = {(1 - ax) * (1 - ay), ax * (1 - ay), (1 - ax) * ay, ax * ay};
  const int xs[4] = {x0, x0 + 1, x0, x0 + 1}, ys[4] = {y0, y0, y0 + 1, y0 + 1};
  for (int k = 0; k < 4; ++k) {
    if (xs[k] < 0 || xs[k] >= d.w || ys[k] < 0 || ys[k] >= d.h || wts[k] == 0.0f) continue;
    float z = d.at(xs[k], ys[k]);
    if (!std::isfinite(z)) z = 0.0f;  // invalid depth samples as zero padding
    const float* n = normals + 3 * (static_cast<long>(ys[k]) * d.w + xs[k]);
    s.depth += wts[k] * z;
    s.nx += wts[k] * n[0];
    s.ny += wts[k] * n[1];
    s.nz += wts[k] * n[2];
  }
  return s;
}

}  // namespace

void OrganizedNormals(const DepthMap& depth, const Pinhole& K, double min_depth, double max_depth,
                      std::vector<float>* normals) {
  const int w = depth.w, h = depth.h;
  normals->assign(3 * static_cast<size_t>(w) * h, 0.0f);
  const float ifx = static_cast<float>(1.0 / K.fx), ify = static_cast<float>(1.0 / K.fy);
  const float cx = static_cast<float>(K.cx), cy = static_cast<float>(K.cy);
  auto point = [&](int x, int y, float out[3]) {
    const float z = depth.at(x, y);
    out[0] = (x - cx) * ifx * z;
    out[1] = (y - cy) * ify * z;
    out[2] = z;
    return ValidDepth(z, min_depth, max_depth);
  };
  for (int y = 1; y + 1 < h; ++y) {
    for (int x = 1; x + 1 < w; ++x) {
      float l[3], r[3], u[3], d[3];
      if (!ValidDepth(depth.at(x, y), min_depth, max_depth)) continue;
      if (!point(x - 1, y, l) || !point(x + 1, y, r) || !point(x, y - 1, u) || !point(x, y + 1, d)) continue;
      const float dx[3] = {r[0] - l[0], r[1] - l[1], r[2] - l[2]};
      const float dy[3] = {d[0] - u[0], d[1] - u[1], d[2] - u[2]};
      const float n[3] = {dx[1] * dy[2] - dx[2] * dy[1], dx[2] * dy[0] - dx[0] * dy[2],
                          dx[0] * dy[1] - dx[1] * dy[0]};
      const float inv = 1.0f / (std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]) + 1e-9f);
      float* o = normals->data() + 3 * (static_cast<size_t>(y) * w + x);
      o[0] = n[0] * inv;
      o[1] = n[1] * inv;
      o[2] = n[2] * inv;
    }
  }
}

GNSummary SolveTranslationGN(const DepthMap& cur, const SigmaMap& sigma_cur, const Pinhole& K_cur,
                             const DepthMap& prev, const Pinhole& K_prev, const Eigen::Isometry3d& prev_T_cur,
                             const GaussNewtonConfig& cfg, GNWorkspace* ws) {
  GNSummary s;
  s.t_raw = prev_T_cur.translation();
  s.t_gn = s.t_raw;
  if (cur.empty() || prev.empty() || cfg.pixel_stride <= 0 || cfg.iterations <= 0) {
    s.reason = "empty depth map or bad configuration";
    return s;
  }
  if (!prev_T_cur.matrix().allFinite()) {
    s.reason = "non-finite relative pose";
    return s;
  }
  const Eigen::Matrix3f R = prev_T_cur.linear().cast<float>();
  const double lo = cfg.min_depth, hi = cfg.max_depth;
  const bool use_sigma = !sigma_cur.empty();

  // Source pixels: R P, D/fx, D/fy, σ_u², σ_v² (variances from the log-variances).
  ws->src.clear();
  for (int y = 0; y < cur.h; y += cfg.pixel_stride) {
    for (int x = 0; x < cur.w; x += cfg.pixel_stride) {
      const float D = cur.at(x, y);
      if (!ValidDepth(D, lo, hi)) continue;
      float vu = 0.0f, vv = 0.0f;
      if (use_sigma) {
        vu = std::exp(sigma_cur.su(x, y));
        vv = std::exp(sigma_cur.sv(x, y));
        if (!std::isfinite(vu) || !std::isfinite(vv)) continue;  // unknown uncertainty: not usable
      }
      const Eigen::Vector3f P = K_cur.Unproject(x, y, D).cast<float>();
      const Eigen::Vector3f RP = R * P;
      const float row[kSrc] = {
          RP.x(), RP.y(), RP.z(),  static_cast<float>(D / K_cur.fx), static_cast<float>(D / K_cur.fy),
          vu,     vv,     P.norm()};
      ws->src.insert(ws->src.end(), row, row + kSrc);
    }
  }
  if (ws->src.empty()) {
    s.status = GNStatus::kNoValidPixels;
    s.reason = "no source pixel with a valid depth";
    return s;
  }
  // Range gate: keep source points closer than 3 × the median camera distance (drops far background).
  ws->scratch.clear();
  for (size_t i = 0; i < ws->src.size(); i += kSrc) ws->scratch.push_back(ws->src[i + 7]);
  const float max_dist = static_cast<float>(cfg.max_dist_over_median) * Median(&ws->scratch);
  {
    size_t k = 0;
    for (size_t i = 0; i < ws->src.size(); i += kSrc) {
      if (!(ws->src[i + 7] < max_dist)) continue;
      if (k != i)
        std::copy(ws->src.begin() + static_cast<long>(i), ws->src.begin() + static_cast<long>(i + kSrc),
                  ws->src.begin() + static_cast<long>(k));
      k += kSrc;
    }
    ws->src.resize(k);
  }
  const size_t n_src = ws->src.size() / kSrc;
  if (n_src == 0) {
    s.status = GNStatus::kNoValidPixels;
    s.reason = "no source pixel passed the range gate";
    return s;
  }
  OrganizedNormals(prev, K_prev, lo, hi, &ws->normals);
  ws->res.resize(n_src * kRes);
  ws->mask.resize(n_src);

  const float fx = static_cast<float>(K_prev.fx), fy = static_cast<float>(K_prev.fy);
  const float cx = static_cast<float>(K_prev.cx), cy = static_cast<float>(K_prev.cy);
  const Eigen::Vector3f Rc0 = R.col(0), Rc1 = R.col(1);
  const float umax = static_cast<float>(prev.w - 1), vmax = static_cast<float>(prev.h - 1);
  const double sigma0_sq = cfg.sigma0 * cfg.sigma0;
  const double clamp_norm = s.t_raw.norm() + cfg.step_clamp_eps;

  Eigen::Vector3d t = s.t_raw;
  Eigen::Matrix3d H_last = Eigen::Matrix3d::Zero(), H_unit_last = Eigen::Matrix3d::Zero();
  for (int it = 0; it < cfg.iterations; ++it) {
    const float tx = static_cast<float>(t.x()), ty = static_cast<float>(t.y()),
                tz = static_cast<float>(t.z());
    // Pass 1: residuals, the geometric masks and the residual std of the survivors.
    ws->scratch.clear();
    for (size_t i = 0; i < n_src; ++i) {
      const float* p = &ws->src[i * kSrc];
      float* o = &ws->res[i * kRes];
      ws->mask[i] = 0;
      const float X = p[0] + tx, Y = p[1] + ty, Z = p[2] + tz;
      if (!(Z > 0.0f)) continue;
      const float iz = 1.0f / std::max(Z, 1e-6f);
      const float u = fx * X * iz + cx, v = fy * Y * iz + cy;
      if (!(u >= 0.0f && u <= umax && v >= 0.0f && v <= vmax)) continue;
      const Sample q = SampleBilinear(prev, ws->normals.data(), u, v);
      if (!ValidDepth(q.depth, lo, hi)) continue;
      const float nn = std::sqrt(q.nx * q.nx + q.ny * q.ny + q.nz * q.nz);
      if (!(nn > cfg.min_normal_norm)) continue;
      const float nx = q.nx / nn, ny = q.ny / nn, nz = q.nz / nn;
      const float Qx = (u - cx) / fx * q.depth, Qy = (v - cy) / fy * q.depth, Qz = q.depth;
      o[0] = nx * (X - Qx) + ny * (Y - Qy) + nz * (Z - Qz);
      o[1] = nx;
      o[2] = ny;
      o[3] = nz;
      const float cu =
          (nx * Rc0.x() + ny * Rc0.y() + nz * Rc0.z()) * p[3];  // Eq. (7): c_u = (n^T R)_x D / f_x
      const float cv = (nx * Rc1.x() + ny * Rc1.y() + nz * Rc1.z()) * p[4];
      o[5] = static_cast<float>(cu * cu * p[5] + cv * cv * p[6] + sigma0_sq);  // var_r (std² keeps the order)
      ws->mask[i] = 1;
      ws->scratch.push_back(o[5]);
    }
    const int valid = static_cast<int>(ws->scratch.size());
    if (it == 0) s.valid_first = valid;
    s.valid_last = valid;
    if (valid == 0) break;
    const double med_var = Median(&ws->scratch);  // median(std)² (std ↦ std² is monotonic)
    const double half_alpha = 0.5 * cfg.weight_alpha;
    // Pass 3: weights w = clamp((median(std)/std)^α), normal equations.
    Eigen::Matrix3d H = Eigen::Matrix3d::Zero(), Hu = Eigen::Matrix3d::Zero();
    Eigen::Vector3d b = Eigen::Vector3d::Zero();
    double h[6] = {0, 0, 0, 0, 0, 0}, hu[6] = {0, 0, 0, 0, 0, 0};
    double wsum = 0.0, wr2 = 0.0;
    for (size_t i = 0; i < n_src; ++i) {
      if (!ws->mask[i]) continue;
      const float* o = &ws->res[i * kRes];
      // w = (median(std) / std)^α = (median(var) / var)^(α/2); α = 2 (the default) needs no pow.
      const double ratio = med_var / o[5];
      const double wt =
          std::clamp(half_alpha == 1.0 ? ratio : std::pow(ratio, half_alpha), cfg.weight_min, cfg.weight_max);
      const double nx = o[1], ny = o[2], nz = o[3];
      h[0] += wt * nx * nx, h[1] += wt * nx * ny, h[2] += wt * nx * nz;
      h[3] += wt * ny * ny, h[4] += wt * ny * nz, h[5] += wt * nz * nz;
      hu[0] += nx * nx, hu[1] += nx * ny, hu[2] += nx * nz, hu[3] += ny * ny, hu[4] += ny * nz,
          hu[5] += nz * nz;
      const double wr = wt * o[0];
      b[0] -= wr * nx, b[1] -= wr * ny, b[2] -= wr * nz;
      wsum += wt;
      wr2 += wr * o[0];
    }
    H << h[0], h[1], h[2], h[1], h[3], h[4], h[2], h[4], h[5];
    Hu << hu[0], hu[1], hu[2], hu[1], hu[3], hu[4], hu[2], hu[4], hu[5];
    const double wrmse = wsum > 0.0 ? std::sqrt(wr2 / wsum) : 0.0;
    if (it == 0) s.wrmse_first = wrmse;
    s.wrmse_last = wrmse;
    H_last = H;
    H_unit_last = Hu;
    // Damped solve, step clamp.
    const double lambda = cfg.damping * (H.diagonal().mean() + 1e-6);
    Eigen::LDLT<Eigen::Matrix3d> ldlt(H + lambda * Eigen::Matrix3d::Identity());
    Eigen::Vector3d dt =
        ldlt.info() == Eigen::Success ? Eigen::Vector3d(ldlt.solve(b)) : Eigen::Vector3d::Zero();
    if (!dt.allFinite()) dt.setZero();
    const double dn = dt.norm();
    if (dn > clamp_norm) dt *= clamp_norm / dn;
    t += dt;
    s.iterations = it + 1;
  }
  if (s.valid_last == 0) {
    s.status = GNStatus::kNoValidPixels;
    s.reason = "no pixel passed the validity masks";
    return s;
  }
  const double hn = H_unit_last.norm();
  s.hessian_rel = hn > 0.0 ? (H_last - H_unit_last).norm() / hn : 0.0;
  if (!t.allFinite()) {
    s.status = GNStatus::kBadInput;
    s.reason = "non-finite translation";
    return s;
  }
  if (!(s.wrmse_last <= cfg.max_wrmse_ratio * s.wrmse_first)) {
    s.status = GNStatus::kRejectedWrmse;
    s.reason = "weighted RMSE did not decrease";
    return s;
  }
  if (cfg.hessian_check && !(s.hessian_rel <= cfg.hessian_rel_threshold)) {
    s.status = GNStatus::kRejectedHessian;
    s.reason = "uncertainty-weighted Hessian differs too much from the unit one";
    return s;
  }
  s.status = GNStatus::kAccepted;
  s.t_gn = t;
  s.reason = "accepted";
  return s;
}

Eigen::Vector3d FuseTranslation(const GNSummary& gn, double s_edge, double mu) {
  if (!gn.accepted()) return s_edge * gn.t_raw;
  return (1.0 - mu) * s_edge * gn.t_raw + mu * gn.t_gn;  // Eq. (12)
}

}  // namespace sure::core
