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
      using V = Eigen::Map<const Eigen::Vector3f>;
      const Eigen::Vector3f n = OrganizedNormalDirection(V(l), V(r), V(u), V(d));
      const float inv = 1.0f / (std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]) + 1e-9f);
      o[1] = n[0] * inv;
      o[2] = n[1] * inv;
      o[3] = n[2] * inv;
    }
    o[0] = o[1] = o[2] = o[3] = 0.0f;  // padding column
  }
}

// §4 step 1, gather: the source pixels of cur (every pixel_stride-th) with a valid depth and a finite σ, as
// rows of GNWorkspace::src: R P, D/fx, D/fy, σ_u², σ_v², |P|. ws->src only grows (no zero fill per call).
// Returns the rows in use.
size_t GatherSource(const DepthMap& cur, const SigmaMap& sigma_cur, const Pinhole& K_cur,
                    const Eigen::Matrix3f& R, const GaussNewtonConfig& cfg, GNWorkspace* ws) {
  const double lo = cfg.min_depth, hi = cfg.max_depth;
  const bool use_sigma = !sigma_cur.empty();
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
  return n_src;
}

// §4 step 4, the range gate (fixed per call): keeps the source points closer than max_dist_over_median × the
// median camera distance |P| (drops far background), compacting the rows in order. Returns the rows kept.
size_t RangeGate(size_t n_src, double max_dist_over_median, GNWorkspace* ws) {
  if (ws->scratch.size() < n_src) ws->scratch.resize(n_src);
  float* scratch = ws->scratch.data();
  for (size_t i = 0; i < n_src; ++i) scratch[i] = ws->src[i * kSrc + 7];
  const float max_dist = static_cast<float>(max_dist_over_median) * Median(scratch, n_src, &ws->keys);
  float* src = ws->src.data();
  size_t k = 0;
  for (size_t i = 0; i < n_src; ++i) {
    const float* p = src + i * kSrc;
    if (!(p[7] < max_dist)) continue;
    if (k != i)
      for (int j = 0; j < kSrc; ++j) src[k * kSrc + j] = p[j];
    ++k;
  }
  return k;
}

// The previous frame as the residuals see it: the packed (depth, normal) map and its camera, in float.
struct PrevView {
  const float* prev4;
  int stride;
  float fx, fy, cx, cy, ifx, ify, umax, vmax;
  PrevView(const GNWorkspace& ws, const DepthMap& prev, const Pinhole& K)
      : prev4(ws.prev4.data()),
        stride(prev.w + 1),
        fx(static_cast<float>(K.fx)),
        fy(static_cast<float>(K.fy)),
        cx(static_cast<float>(K.cx)),
        cy(static_cast<float>(K.cy)),
        ifx(1.0f / fx),
        ify(1.0f / fy),
        umax(static_cast<float>(prev.w - 1)),
        vmax(static_cast<float>(prev.h - 1)) {}
};

// This iteration's residuals of the valid pixels, packed in order (structure of arrays, n_src each).
struct Residuals {
  float *r, *nx, *ny, *nz, *var;
  Residuals(GNWorkspace* ws, size_t n_src) {
    if (ws->res.size() < n_src * kRes) ws->res.resize(n_src * kRes);
    r = ws->res.data();
    nx = r + n_src;
    ny = nx + n_src;
    nz = ny + n_src;
    var = nz + n_src;
  }
};

// §4 steps 1–5 at translation t: project every source point into prev, sample depth and normal (step 2), mask
// (step 4), residual r = ñ · (X − Q) (step 3, PointToPlaneResidual) and its variance from (c_u, c_v)
// (step 5, ResidualPixelJacobian, ResidualVariance). Returns the valid pixels.
int ComputeResiduals(const GNWorkspace& ws, size_t n_src, const Eigen::Vector3f& t, const Eigen::Matrix3f& R,
                     const PrevView& pv, const GaussNewtonConfig& cfg, Residuals* out) {
  const double lo = cfg.min_depth, hi = cfg.max_depth, sigma0_sq = cfg.sigma0 * cfg.sigma0;
  const float min_nn = static_cast<float>(cfg.min_normal_norm);
  int valid = 0;
  for (size_t i = 0; i < n_src; ++i) {
    const float* p = &ws.src[i * kSrc];
    const Eigen::Vector3f X(p[0] + t.x(), p[1] + t.y(), p[2] + t.z());
    if (!(X.z() > 0.0f)) continue;
    const float iz = 1.0f / std::max(X.z(), 1e-6f);
    const float u = pv.fx * X.x() * iz + pv.cx, v = pv.fy * X.y() * iz + pv.cy;
    if (!(u >= 0.0f && u <= pv.umax && v >= 0.0f && v <= pv.vmax)) continue;
    const Sample q = SampleBilinear(pv.prev4, pv.stride, u, v);
    if (!ValidDepth(q.depth, lo, hi)) continue;
    const float nn = std::sqrt(q.nx * q.nx + q.ny * q.ny + q.nz * q.nz);
    if (!(nn > min_nn)) continue;
    const float inn = 1.0f / nn;
    const Eigen::Vector3f n(q.nx * inn, q.ny * inn, q.nz * inn);
    const Eigen::Vector3f Q((u - pv.cx) * pv.ifx * q.depth, (v - pv.cy) * pv.ify * q.depth, q.depth);
    out->r[valid] = PointToPlaneResidual(n, X, Q);
    out->nx[valid] = n.x();
    out->ny[valid] = n.y();
    out->nz[valid] = n.z();
    const Eigen::Vector2f c = ResidualPixelJacobian(n, R, p[3], p[4]);
    out->var[valid++] = ResidualVariance(c, p[5], p[6], sigma0_sq);
  }
  return valid;
}

// §4 step 6, weights ("median" mode): w = clamp((median(std)/std)^α) = clamp((median(var)/var)^(α/2))
// (std ↦ std² is monotonic, so median(var) = median(std)²; α = 2, the default, needs no pow).
void ComputeWeights(const Residuals& res, int n, const GaussNewtonConfig& cfg, GNWorkspace* ws, float* wts) {
  const double med_var = Median(res.var, static_cast<size_t>(n), &ws->keys);
  const float half_alpha = static_cast<float>(0.5 * cfg.weight_alpha), mv = static_cast<float>(med_var);
  const float wmin = static_cast<float>(cfg.weight_min), wmax = static_cast<float>(cfg.weight_max);
  if (half_alpha == 1.0f) {
    for (int k = 0; k < n; ++k) wts[k] = std::min(std::max(mv / res.var[k], wmin), wmax);
  } else {
    for (int k = 0; k < n; ++k)
      wts[k] = std::min(std::max(std::pow(mv / res.var[k], half_alpha), wmin), wmax);
  }
}

struct NormalEquations {
  Eigen::Matrix3d H, H_unit;  // Σ w ñ ñ^T, Σ ñ ñ^T
  Eigen::Vector3d b;          // −Σ w r ñ
  double wrmse = 0.0;         // sqrt(Σ w r² / Σ w)
};

// §4 step 7, normal equations (lane_sums.h: fixed summation order): H (6 unique entries), the unit-weight H
// (6), Σ w r ñ (3), Σ w, Σ w r².
NormalEquations BuildNormalEquations(const Residuals& res, const float* wts, int n) {
  double sums[17];
  LaneBlockSums(
      static_cast<size_t>(n),
      [&](size_t k, float(&acc)[17][8], size_t l) {
        const float wt = wts[k];
        const float nx = res.nx[k], ny = res.ny[k], nz = res.nz[k], r = res.r[k];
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
  NormalEquations ne;
  ne.b = Eigen::Vector3d(-sums[12], -sums[13], -sums[14]);
  ne.H << h[0], h[1], h[2], h[1], h[3], h[4], h[2], h[4], h[5];
  ne.H_unit << hu[0], hu[1], hu[2], hu[1], hu[3], hu[4], hu[2], hu[4], hu[5];
  ne.wrmse = wsum > 0.0 ? std::sqrt(wr2 / wsum) : 0.0;
  return ne;
}

// §4 step 7, the update: (H + damping · mean(diag H) · I) Δt = b, |Δt| clamped to clamp_norm.
Eigen::Vector3d DampedStep(const NormalEquations& ne, double damping, double clamp_norm) {
  const double lambda = damping * (ne.H.diagonal().mean() + 1e-6);
  Eigen::LDLT<Eigen::Matrix3d> ldlt(ne.H + lambda * Eigen::Matrix3d::Identity());
  Eigen::Vector3d dt =
      ldlt.info() == Eigen::Success ? Eigen::Vector3d(ldlt.solve(ne.b)) : Eigen::Vector3d::Zero();
  if (!dt.allFinite()) dt.setZero();
  const double dn = dt.norm();
  if (dn > clamp_norm) dt *= clamp_norm / dn;
  return dt;
}

// §4 step 8, the gate: valid pixels, a finite t, wrmse_last ≤ max_wrmse_ratio · wrmse_first and, with the
// Hessian check, ‖H_σ − H_unit‖_F / ‖H_unit‖_F within the threshold (of the last iteration).
void Accept(const Eigen::Vector3d& t, const NormalEquations& last, const GaussNewtonConfig& cfg,
            GNSummary* s) {
  if (s->valid_last == 0) {
    s->status = GNStatus::kNoValidPixels;
    s->reason = "no pixel passed the validity masks";
    return;
  }
  const double hn = last.H_unit.norm();
  s->hessian_rel = hn > 0.0 ? (last.H - last.H_unit).norm() / hn : 0.0;
  if (!t.allFinite()) {
    s->status = GNStatus::kBadInput;
    s->reason = "non-finite translation";
    return;
  }
  if (!(s->wrmse_last <= cfg.max_wrmse_ratio * s->wrmse_first)) {
    s->status = GNStatus::kRejectedWrmse;
    s->reason = "weighted RMSE did not decrease";
    return;
  }
  if (cfg.hessian_check && !(s->hessian_rel <= cfg.hessian_rel_threshold)) {
    s->status = GNStatus::kRejectedHessian;
    s->reason = "uncertainty-weighted Hessian differs too much from the unit one";
    return;
  }
  s->status = GNStatus::kAccepted;
  s->t_gn = t;
  s->reason = "accepted";
}

}  // namespace

// §4: gather, gate, then per iteration residuals, weights, normal equations and a damped step; accept.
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
  size_t n_src = GatherSource(cur, sigma_cur, K_cur, R, cfg, ws);
  if (n_src == 0) {
    s.status = GNStatus::kNoValidPixels;
    s.reason = "no source pixel with a valid depth";
    return s;
  }
  n_src = RangeGate(n_src, cfg.max_dist_over_median, ws);
  if (n_src == 0) {
    s.status = GNStatus::kNoValidPixels;
    s.reason = "no source pixel passed the range gate";
    return s;
  }
  PackPrev(prev, K_prev, cfg.min_depth, cfg.max_depth, &ws->points, &ws->prev4);
  const PrevView pv(*ws, prev, K_prev);
  Residuals res(ws, n_src);
  float* const wts = ws->scratch.data();  // this iteration's weights (n_src ≤ scratch size after the gate)
  const double clamp_norm = s.t_raw.norm() + cfg.step_clamp_eps;

  Eigen::Vector3d t = s.t_raw;
  NormalEquations last;
  last.H.setZero();
  last.H_unit.setZero();
  for (int it = 0; it < cfg.iterations; ++it) {
    const int n_valid = ComputeResiduals(*ws, n_src, t.cast<float>(), R, pv, cfg, &res);
    if (it == 0) s.valid_first = n_valid;
    s.valid_last = n_valid;
    if (n_valid == 0) break;
    ComputeWeights(res, n_valid, cfg, ws, wts);
    last = BuildNormalEquations(res, wts, n_valid);
    if (it == 0) s.wrmse_first = last.wrmse;
    s.wrmse_last = last.wrmse;
    t += DampedStep(last, cfg.damping, clamp_norm);
    s.iterations = it + 1;
  }
  Accept(t, last, cfg, &s);
  return s;
}

}  // namespace sure::core
