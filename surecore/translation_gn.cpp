#include "surecore/translation_gn.h"

#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>

#include "surecore/lane_sums.h"
#include "surecore/select.h"

namespace sure::core {

namespace {

constexpr int kSrc = 8;  // floats per source pixel in GNWorkspace::src
constexpr int kRes = 5;  // floats per source pixel in GNWorkspace::res (five arrays: r, ñ, var_r)

// exp with a one-entry memo: σ maps hold long runs of equal log-variances (constant heads, saturated
// regions), and repeating the previous argument costs a compare instead of an exp. Same values as std::exp.
struct ExpMemo {
  float arg = 0.0f, value = 1.0f;  // exp(0) = 1 exactly
  float operator()(float v) {
    if (v != arg) {  // NaN never compares equal: recomputed, stays NaN
      arg = v;
      value = std::exp(v);
    }
    return value;
  }
};

// Bilinear sample (align_corners: pixel coordinates, zero padding) of the packed prev (depth, normal) map.
// The caller guarantees 0 ≤ u ≤ w − 1 and 0 ≤ v ≤ h − 1; the zero last row/column of the padded map stands
// for the taps outside the image (their weight is 0 there anyway).
struct Sample {
  float depth, nx, ny, nz;
};
inline Sample SampleBilinear(const float* prev4, int stride, float u, float v) {
  const int x0 = static_cast<int>(u), y0 = static_cast<int>(v);  // u, v ≥ 0: truncation is floor
  const float ax = u - static_cast<float>(x0), ay = v - static_cast<float>(y0);
  const float w00 = (1 - ax) * (1 - ay), w01 = ax * (1 - ay), w10 = (1 - ax) * ay, w11 = ax * ay;
  const float* p0 = prev4 + 4 * (static_cast<long>(y0) * stride + x0);
  const float* p1 = p0 + 4 * static_cast<long>(stride);
  Sample s;
  s.depth = w00 * p0[0] + w01 * p0[4] + w10 * p1[0] + w11 * p1[4];
  s.nx = w00 * p0[1] + w01 * p0[5] + w10 * p1[1] + w11 * p1[5];
  s.ny = w00 * p0[2] + w01 * p0[6] + w10 * p1[2] + w11 * p1[6];
  s.nz = w00 * p0[3] + w01 * p0[7] + w10 * p1[3] + w11 * p1[7];
  return s;
}

// Packs depth (non-finite as 0: zero padding) and the organised normals of OrganizedNormals (same
// expressions, each back-projected point computed once into `points`: x, y, z, valid) per pixel into a
// (w+1)×(h+1) map, zero outside.
void PackPrev(const DepthMap& depth, const Pinhole& K, double min_depth, double max_depth,
              std::vector<float>* points, std::vector<float>* prev4) {
  const int w = depth.w, h = depth.h, stride = w + 1;
  const float ifx = static_cast<float>(1.0 / K.fx), ify = static_cast<float>(1.0 / K.fy);
  const float cx = static_cast<float>(K.cx), cy = static_cast<float>(K.cy);
  points->resize(4 * static_cast<size_t>(w) * h);
  for (int y = 0; y < h; ++y) {
    float* p = points->data() + 4 * static_cast<size_t>(y) * w;
    for (int x = 0; x < w; ++x, p += 4) {
      const float z = depth.at(x, y);
      p[0] = (x - cx) * ifx * z;
      p[1] = (y - cy) * ify * z;
      p[2] = z;
      p[3] = ValidDepth(z, min_depth, max_depth) ? 1.0f : 0.0f;
    }
  }
  prev4->resize(4 * static_cast<size_t>(stride) * (h + 1));  // every entry is written below
  std::fill(prev4->begin() + 4 * static_cast<long>(stride) * h, prev4->end(), 0.0f);  // padding row
  for (int y = 0; y < h; ++y) {
    const float* c = points->data() + 4 * static_cast<size_t>(y) * w;
    float* o = prev4->data() + 4 * static_cast<size_t>(y) * stride;
    for (int x = 0; x < w; ++x, c += 4, o += 4) {
      o[0] = std::isfinite(c[2]) ? c[2] : 0.0f;
      o[1] = o[2] = o[3] = 0.0f;
      if (y == 0 || y + 1 == h || x == 0 || x + 1 == w || c[3] == 0.0f) continue;
      const float *l = c - 4, *r = c + 4, *u = c - 4 * w, *d = c + 4 * w;
      if (l[3] == 0.0f || r[3] == 0.0f || u[3] == 0.0f || d[3] == 0.0f) continue;
      const float dx[3] = {r[0] - l[0], r[1] - l[1], r[2] - l[2]};
      const float dy[3] = {d[0] - u[0], d[1] - u[1], d[2] - u[2]};
      const float n[3] = {dx[1] * dy[2] - dx[2] * dy[1], dx[2] * dy[0] - dx[0] * dy[2],
                          dx[0] * dy[1] - dx[1] * dy[0]};
      const float inv = 1.0f / (std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]) + 1e-9f);
      o[1] = n[0] * inv;
      o[2] = n[1] * inv;
      o[3] = n[2] * inv;
    }
    o[0] = o[1] = o[2] = o[3] = 0.0f;  // padding column
  }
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

  // Source pixels: R P, D/fx, D/fy, σ_u², σ_v² (variances from the log-variances). ws->src only grows (no
  // zero fill per call); n_src counts the rows in use.
  const size_t max_src = static_cast<size_t>((cur.w + cfg.pixel_stride - 1) / cfg.pixel_stride) *
                         ((cur.h + cfg.pixel_stride - 1) / cfg.pixel_stride) * kSrc;
  if (ws->src.size() < max_src) ws->src.resize(max_src);
  ws->xn.resize(cur.w);
  for (int x = 0; x < cur.w; ++x) ws->xn[x] = (x - K_cur.cx) / K_cur.fx;  // as Unproject: ((x − cx) / fx) z
  size_t n_src = 0;
  ExpMemo exp_u, exp_v;
  for (int y = 0; y < cur.h; y += cfg.pixel_stride) {
    const double yn = (y - K_cur.cy) / K_cur.fy;
    for (int x = 0; x < cur.w; x += cfg.pixel_stride) {
      const float D = cur.at(x, y);
      if (!ValidDepth(D, lo, hi)) continue;
      float vu = 0.0f, vv = 0.0f;
      if (use_sigma) {
        vu = exp_u(sigma_cur.su(x, y));
        vv = exp_v(sigma_cur.sv(x, y));
        if (!std::isfinite(vu) || !std::isfinite(vv)) continue;  // unknown uncertainty: not usable
      }
      const Eigen::Vector3f P(static_cast<float>(ws->xn[x] * D), static_cast<float>(yn * D), D);
      const Eigen::Vector3f RP = R * P;
      float* row = &ws->src[n_src++ * kSrc];
      row[0] = RP.x();
      row[1] = RP.y();
      row[2] = RP.z();
      row[3] = static_cast<float>(D / K_cur.fx);
      row[4] = static_cast<float>(D / K_cur.fy);
      row[5] = vu;
      row[6] = vv;
      row[7] = P.norm();
    }
  }
  if (n_src == 0) {
    s.status = GNStatus::kNoValidPixels;
    s.reason = "no source pixel with a valid depth";
    return s;
  }
  // Range gate: keep source points closer than 3 × the median camera distance (drops far background).
  if (ws->scratch.size() < n_src) ws->scratch.resize(n_src);
  float* scratch = ws->scratch.data();
  for (size_t i = 0; i < n_src; ++i) scratch[i] = ws->src[i * kSrc + 7];
  const float max_dist = static_cast<float>(cfg.max_dist_over_median) * Median(scratch, n_src, &ws->keys);
  {
    float* src = ws->src.data();
    size_t k = 0;
    for (size_t i = 0; i < n_src; ++i) {
      const float* p = src + i * kSrc;
      if (!(p[7] < max_dist)) continue;
      if (k != i)
        for (int j = 0; j < kSrc; ++j) src[k * kSrc + j] = p[j];
      ++k;
    }
    n_src = k;
  }
  if (n_src == 0) {
    s.status = GNStatus::kNoValidPixels;
    s.reason = "no source pixel passed the range gate";
    return s;
  }
  PackPrev(prev, K_prev, lo, hi, &ws->points, &ws->prev4);
  const int stride4 = prev.w + 1;
  if (ws->res.size() < n_src * kRes) ws->res.resize(n_src * kRes);
  float* const r_res = ws->res.data();  // structure of arrays: r, n_x, n_y, n_z, var_r, n_src each
  float* const r_nx = r_res + n_src;
  float* const r_ny = r_nx + n_src;
  float* const r_nz = r_ny + n_src;
  float* const r_var = r_nz + n_src;

  const float fx = static_cast<float>(K_prev.fx), fy = static_cast<float>(K_prev.fy);
  const float cx = static_cast<float>(K_prev.cx), cy = static_cast<float>(K_prev.cy);
  const float ifx = 1.0f / fx, ify = 1.0f / fy;
  const float min_nn = static_cast<float>(cfg.min_normal_norm);
  const Eigen::Vector3f Rc0 = R.col(0), Rc1 = R.col(1);
  const float umax = static_cast<float>(prev.w - 1), vmax = static_cast<float>(prev.h - 1);
  const double sigma0_sq = cfg.sigma0 * cfg.sigma0;
  const double clamp_norm = s.t_raw.norm() + cfg.step_clamp_eps;

  Eigen::Vector3d t = s.t_raw;
  Eigen::Matrix3d H_last = Eigen::Matrix3d::Zero(), H_unit_last = Eigen::Matrix3d::Zero();
  for (int it = 0; it < cfg.iterations; ++it) {
    const float tx = static_cast<float>(t.x()), ty = static_cast<float>(t.y()),
                tz = static_cast<float>(t.z());
    // Pass 1: residuals of the pixels that pass the geometric masks, packed in order, and their variances.
    size_t valid = 0;
    for (size_t i = 0; i < n_src; ++i) {
      const float* p = &ws->src[i * kSrc];
      const float X = p[0] + tx, Y = p[1] + ty, Z = p[2] + tz;
      if (!(Z > 0.0f)) continue;
      const float iz = 1.0f / std::max(Z, 1e-6f);
      const float u = fx * X * iz + cx, v = fy * Y * iz + cy;
      if (!(u >= 0.0f && u <= umax && v >= 0.0f && v <= vmax)) continue;
      const Sample q = SampleBilinear(ws->prev4.data(), stride4, u, v);
      if (!ValidDepth(q.depth, lo, hi)) continue;
      const float nn = std::sqrt(q.nx * q.nx + q.ny * q.ny + q.nz * q.nz);
      if (!(nn > min_nn)) continue;
      const float inn = 1.0f / nn;
      const float nx = q.nx * inn, ny = q.ny * inn, nz = q.nz * inn;
      const float Qx = (u - cx) * ifx * q.depth, Qy = (v - cy) * ify * q.depth, Qz = q.depth;
      r_res[valid] = nx * (X - Qx) + ny * (Y - Qy) + nz * (Z - Qz);
      r_nx[valid] = nx;
      r_ny[valid] = ny;
      r_nz[valid] = nz;
      const float cu =
          (nx * Rc0.x() + ny * Rc0.y() + nz * Rc0.z()) * p[3];  // Eq. (7): c_u = (n^T R)_x D / f_x
      const float cv = (nx * Rc1.x() + ny * Rc1.y() + nz * Rc1.z()) * p[4];
      r_var[valid++] =
          static_cast<float>(cu * cu * p[5] + cv * cv * p[6] + sigma0_sq);  // var_r (std² keeps the order)
    }
    const int n_valid = static_cast<int>(valid);
    if (it == 0) s.valid_first = n_valid;
    s.valid_last = n_valid;
    if (n_valid == 0) break;
    const double med_var = Median(r_var, valid, &ws->keys);  // median(std)² (std ↦ std² is monotonic)
    // Pass 3: weights w = clamp((median(std)/std)^α) = clamp((median(var)/var)^(α/2)) (α = 2, the default,
    // needs no pow), normal equations (lane_sums.h).
    const float half_alpha = static_cast<float>(0.5 * cfg.weight_alpha), mv = static_cast<float>(med_var);
    const float wmin = static_cast<float>(cfg.weight_min), wmax = static_cast<float>(cfg.weight_max);
    float* const wts = scratch;  // this iteration's weights
    if (half_alpha == 1.0f) {
      for (int k = 0; k < n_valid; ++k) wts[k] = std::min(std::max(mv / r_var[k], wmin), wmax);
    } else {
      for (int k = 0; k < n_valid; ++k)
        wts[k] = std::min(std::max(std::pow(mv / r_var[k], half_alpha), wmin), wmax);
    }
    // Sums: H (6 unique entries), the unit-weight H (6), Σ w r ñ (3), Σ w, Σ w r².
    double sums[17];
    LaneBlockSums(
        static_cast<size_t>(n_valid),
        [&](size_t k, float(&acc)[17][8], size_t l) {
          const float wt = wts[k];
          const float nx = r_nx[k], ny = r_ny[k], nz = r_nz[k], r = r_res[k];
          const float wx = wt * nx, wy = wt * ny, wz = wt * nz, wr = wt * r;
          acc[0][l] += wx * nx, acc[1][l] += wx * ny, acc[2][l] += wx * nz;
          acc[3][l] += wy * ny, acc[4][l] += wy * nz, acc[5][l] += wz * nz;
          acc[6][l] += nx * nx, acc[7][l] += nx * ny, acc[8][l] += nx * nz;
          acc[9][l] += ny * ny, acc[10][l] += ny * nz, acc[11][l] += nz * nz;
          acc[12][l] += wr * nx, acc[13][l] += wr * ny, acc[14][l] += wr * nz;
          acc[15][l] += wt, acc[16][l] += wr * r;
        },
        sums);
    const double* h = sums;
    const double* hu = sums + 6;
    const double wsum = sums[15], wr2 = sums[16];
    Eigen::Matrix3d H, Hu;
    const Eigen::Vector3d b(-sums[12], -sums[13], -sums[14]);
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
