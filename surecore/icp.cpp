#include "surecore/icp.h"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include "surecore/lie.h"
#include "surecore/status.h"

namespace sure::core {
namespace {

constexpr float kMaxPlaneSine = 0.25f;

// Back-projected points and organised normals of a depth map (NaN normal where undefined).
struct Surface {
  int w = 0, h = 0;
  std::vector<Eigen::Vector3f> p, n;
  bool valid(int x, int y) const { return std::isfinite(n[size_t(y) * w + x].x()); }
};

Surface make_surface(const DepthMap& d, const Pinhole& K, const IcpConfig& cfg) {
  Surface s;
  s.w = d.w;
  s.h = d.h;
  const float nan = std::numeric_limits<float>::quiet_NaN();
  s.p.assign(size_t(d.w) * d.h, Eigen::Vector3f(nan, nan, nan));
  s.n = s.p;
  for (int y = 0; y < d.h; ++y)
    for (int x = 0; x < d.w; ++x) {
      const float z = d.at(x, y);
      if (ValidDepth(z, cfg.min_depth, cfg.max_depth))
        s.p[size_t(y) * d.w + x] = K.Unproject(x, y, z).cast<float>();
    }
  const int r = cfg.normal_radius;
  for (int y = r; y < d.h - r; ++y)
    for (int x = r; x < d.w - r; ++x) {
      const Eigen::Vector3f& c = s.p[size_t(y) * d.w + x];
      const Eigen::Vector3f &l = s.p[size_t(y) * d.w + x - r], &rr = s.p[size_t(y) * d.w + x + r];
      const Eigen::Vector3f &u = s.p[size_t(y - r) * d.w + x], &dn = s.p[size_t(y + r) * d.w + x];
      if (!std::isfinite(c.z()) || !std::isfinite(l.z()) || !std::isfinite(rr.z()) || !std::isfinite(u.z()) ||
          !std::isfinite(dn.z()))
        continue;
      // Depth discontinuity: neighbours farther apart than a slanted surface could explain.
      const float lim = 0.1f * c.z() * r;
      if (std::abs(l.z() - c.z()) > lim || std::abs(rr.z() - c.z()) > lim || std::abs(u.z() - c.z()) > lim ||
          std::abs(dn.z() - c.z()) > lim)
        continue;
      Eigen::Vector3f n = OrganizedNormalDirection(l, rr, u, dn);
      const float norm = n.norm();
      if (!(norm > 0)) continue;
      n /= norm;
      if (n.dot(c) > 0) n = -n;  // towards the camera
      // Locally planar only: every neighbour within ~15° of the tangent plane (rejects folds and corners).
      bool planar = true;
      for (const Eigen::Vector3f* nb : {&l, &rr, &u, &dn})
        planar = planar && std::abs(n.dot(*nb - c)) <= kMaxPlaneSine * (*nb - c).norm();
      if (!planar) continue;
      s.n[size_t(y) * d.w + x] = n;
    }
  return s;
}

struct Accum {  // normal equations over (ρ, ω, σ); the rigid problem uses the leading 6 × 6 block
  Matrix7d H = Matrix7d::Zero();
  Vector7d b = Vector7d::Zero();
  int pairs = 0, inliers = 0, valid = 0, samples = 0;
  double sq_inlier = 0.0, depth_sum = 0.0;
};

Accum accumulate(const Surface& src, const Surface& tgt, const Pinhole& Kt, const Sim3& T, int stride,
                 double gate, const IcpConfig& cfg) {
  Accum a;
  const Eigen::Matrix3f R = T.R.cast<float>(), sR = (T.s * T.R).cast<float>();
  const Eigen::Vector3f t = T.t.cast<float>();
  const float cos_max = std::cos(float(cfg.max_normal_angle));
  const double delta = cfg.huber_delta;
  for (int y = stride / 2; y < src.h; y += stride)
    for (int x = stride / 2; x < src.w; x += stride) {
      const size_t si = size_t(y) * src.w + x;
      ++a.samples;
      if (!src.valid(x, y)) continue;
      ++a.valid;
      const Eigen::Vector3f q = sR * src.p[si] + t;
      if (q.z() <= 0) continue;
      const Eigen::Vector2d uv = Kt.Project(q.cast<double>());
      const int u = int(std::lround(uv.x())), v = int(std::lround(uv.y()));
      if (u < 0 || v < 0 || u >= tgt.w || v >= tgt.h || !tgt.valid(u, v)) continue;
      const size_t ti = size_t(v) * tgt.w + u;
      const Eigen::Vector3f& pt = tgt.p[ti];
      const Eigen::Vector3f& nt = tgt.n[ti];
      if ((q - pt).norm() > gate) continue;
      if ((R * src.n[si]).dot(nt) < cos_max) continue;
      const double r = double(nt.dot(q - pt));
      const double ar = std::abs(r);
      const double w = ar <= delta ? 1.0 : delta / ar;
      Vector7d J;
      J.head<3>() = nt.cast<double>();
      J.segment<3>(3) = q.cast<double>().cross(nt.cast<double>());
      J[6] = double(nt.dot(q));
      a.H.noalias() += w * J * J.transpose();
      a.b.noalias() += w * r * J;
      ++a.pairs;
      if (ar <= 2.0 * delta) ++a.inliers, a.sq_inlier += r * r;
      a.depth_sum += q.z();
    }
  return a;
}

}  // namespace

IcpResult PointToPlaneIcp(const DepthMap& source, const Pinhole& Ks, const DepthMap& target,
                          const Pinhole& Kt, const Eigen::Isometry3d& init, const IcpConfig& cfg,
                          double scale_init) {
  IcpResult res;
  res.target_T_source = init;
  if (source.empty() || target.empty()) {
    res.message = "empty depth map";
    return res;
  }
  if (!init.matrix().allFinite()) {
    res.message = "non-finite initial pose";
    return res;
  }
  const Surface src = make_surface(source, Ks, cfg), tgt = make_surface(target, Kt, cfg);
  Sim3 T(init.linear(), init.translation(), std::isfinite(scale_init) && scale_init > 0 ? scale_init : 1.0);
  double gate = cfg.max_distance;
  const int finest = std::max(1, cfg.finest_stride);
  int stride = finest;
  for (int level = cfg.levels - 1; level >= 0; --level) {
    stride = finest << level;
    for (int it = 0; it < cfg.max_iterations; ++it) {
      const Accum a = accumulate(src, tgt, Kt, T, stride, std::max(gate, cfg.min_distance), cfg);
      ++res.iterations;
      if (a.pairs < (cfg.estimate_scale ? 7 : 6)) break;
      Vector7d d = Vector7d::Zero();
      if (cfg.estimate_scale)
        d = a.H.ldlt().solve(-a.b);
      else
        d.head<6>() = a.H.topLeftCorner<6, 6>().ldlt().solve(-a.b.head<6>());
      if (!d.allFinite()) break;
      if (cfg.estimate_scale) {
        T = sim3_exp(d) * T;
      } else {
        const Eigen::Isometry3d E = se3_exp(Vector6d(d.head<6>()));
        T = Sim3(E.linear() * T.R, E.linear() * T.t + E.translation(), T.s);
      }
      if (d.norm() < cfg.convergence_step) break;
    }
    gate *= 0.5;
  }
  // Quality at the final estimate, finest level.
  const double final_gate = std::max(gate * 2.0, cfg.min_distance);
  const Accum a = accumulate(src, tgt, Kt, T, stride, final_gate, cfg);
  res.target_T_source = T.isometry();
  res.scale = T.s;
  res.samples = a.samples;
  res.valid_source = a.valid;
  res.inliers = a.inliers;
  res.inlier_ratio = a.valid > 0 ? double(a.inliers) / a.valid : 0.0;
  res.rmse = a.inliers > 0 ? std::sqrt(a.sq_inlier / a.inliers) : 0.0;
  if (a.pairs >= 6) {
    // Scale the rotation block by the mean depth so both blocks are in metres before comparing eigenvalues.
    const double z = a.depth_sum / a.pairs;
    Eigen::Matrix<double, 6, 1> sc;
    sc << 1, 1, 1, 1 / z, 1 / z, 1 / z;
    const Eigen::Matrix<double, 6, 6> Hn =
        sc.asDiagonal() * a.H.topLeftCorner<6, 6>() * sc.asDiagonal() / double(a.pairs);
    res.min_eigenvalue = Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 6, 6>>(Hn).eigenvalues()[0];
  }
  if (!T.IsValid()) {
    res.target_T_source = init;
    res.scale = 1.0;
    res.message = "diverged (non-finite pose)";
    return res;
  }
  res.converged = a.inliers >= 6;
  res.message = res.converged ? "ok" : strformat("too few associations (%d pairs)", a.pairs);
  return res;
}

}  // namespace sure::core
