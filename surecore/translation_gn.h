// Uncertainty-weighted point-to-plane Gauss–Newton on the relative translation with the rotation fixed
// (sure-map-method.md §4, Eqs. 5–8) and the fusion of an accepted edge (Eq. 12).
//
// Unknown: t = translation of prev_T_cur (cur → prev). Residual per source pixel u of cur:
//   X = R D_cur(u) K_cur^{-1} [u, v, 1] + t,   u' = π(K_prev X),
//   Q = D̃_prev(u') K_prev^{-1} [u', 1],  ñ = normalise(n_prev(u'))  (bilinear, align_corners, zero padding)
//   r = ñ · (X − Q),  d r / d t = ñ^T (correspondence held fixed within an iteration, as in the official
//   code)
// Variance (only the source pixel is perturbed): var_r = (c_u σ_u)² + (c_v σ_v)² + σ0², c_u = d r / d u.
// "Point distance < 3 × median" is read as the source point's camera distance |P| (a far-background gate,
// fixed per call); reading it as |X − Q| would discard exactly the pixels that observe a translation error
// along a plane normal once most pixels lie on planes parallel to the error.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <type_traits>
#include <vector>

#include "surecore/camera.h"
#include "surecore/config.h"

namespace sure::core {

enum class GNStatus {
  kAccepted,         // gate passed; t_gn is the refined translation
  kRejectedWrmse,    // wrmse_last / wrmse_first above the gate
  kRejectedHessian,  // Hessian check on and ‖H_σ − H_unit‖_F / ‖H_unit‖_F too large
  kNoValidPixels,    // no pixel survived the validity masks
  kBadInput,         // empty maps, size mismatch, non-finite pose
};

struct GNSummary {
  GNStatus status = GNStatus::kBadInput;
  int iterations = 0;   // GN updates taken
  int valid_first = 0;  // valid pixels in the first / last iteration
  int valid_last = 0;
  double wrmse_first = 0.0;  // weighted RMS point-to-plane residual [m], before the first / last update
  double wrmse_last = 0.0;
  double hessian_rel = 0.0;  // ‖H_σ − H_unit‖_F / ‖H_unit‖_F of the last iteration
  Eigen::Vector3d t_raw = Eigen::Vector3d::Zero();  // input translation of prev_T_cur
  Eigen::Vector3d t_gn = Eigen::Vector3d::Zero();   // refined translation (== t_raw unless accepted)
  const char* reason = "";
  bool accepted() const { return status == GNStatus::kAccepted; }
};

// Reusable buffers: sized on first use, never shrunk, so steady-state calls allocate nothing.
struct GNWorkspace {
  std::vector<float> points;   // back-projected prev pixels: x, y, z, valid
  std::vector<float> prev4;    // prev (depth, nx, ny, nz) per pixel, (w+1)×(h+1) with a zero last row/column
  std::vector<double> xn;      // (x − cx) / fx per column of cur
  std::vector<float> src;      // per source pixel: R P (3), D/fx, D/fy, σ_u², σ_v², |P| (8 floats)
  std::vector<float> res;      // per valid pixel of the current iteration, in order: r, ñ (3), var_r
  std::vector<float> scratch;  // medians
  std::vector<uint32_t> keys;  // selection scratch (select.h)
};

// The residual functions of §4 (Eqs. 6–8), the ones SolveTranslationGN runs (in float) and the tests check
// against central differences (in double). The expressions are written out so that both precisions evaluate
// them in the same order.

// Step 3: the point-to-plane residual r = ñ · (X − Q) of a source point X against the fixed plane (ñ, Q),
// and its Jacobian d r / d t = ñ^T (the correspondence is held fixed within an iteration).
template <typename S>
inline S PointToPlaneResidual(const Eigen::Matrix<S, 3, 1>& n,
                              const std::type_identity_t<Eigen::Matrix<S, 3, 1>>& X,
                              const std::type_identity_t<Eigen::Matrix<S, 3, 1>>& Q,
                              std::type_identity_t<Eigen::Matrix<S, 1, 3>>* d_r_d_t = nullptr) {
  if (d_r_d_t) *d_r_d_t = n.transpose();
  return n.x() * (X.x() - Q.x()) + n.y() * (X.y() - Q.y()) + n.z() * (X.z() - Q.z());
}

// Step 5 (Eq. 7): the Jacobian of the residual with respect to the source pixel (u, v) at fixed depth D,
// (c_u, c_v) = ((n^T R)_x D / f_x, (n^T R)_y D / f_y); here with D / f_x and D / f_y given.
template <typename S>
inline Eigen::Matrix<S, 2, 1> ResidualPixelJacobian(
    const Eigen::Matrix<S, 3, 1>& n, const std::type_identity_t<Eigen::Matrix<S, 3, 3>>& prev_R_cur,
    S D_over_fx, S D_over_fy) {
  const Eigen::Matrix<S, 3, 3>& R = prev_R_cur;
  const S nRx = n.x() * R(0, 0) + n.y() * R(1, 0) + n.z() * R(2, 0);
  const S nRy = n.x() * R(0, 1) + n.y() * R(1, 1) + n.z() * R(2, 1);
  return {nRx * D_over_fx, nRy * D_over_fy};
}
inline Eigen::Vector2d ResidualPixelJacobian(const Eigen::Vector3d& n, const Eigen::Matrix3d& prev_R_cur,
                                             double D, const Pinhole& K_cur) {
  return ResidualPixelJacobian<double>(n, prev_R_cur, D / K_cur.fx, D / K_cur.fy);
}

// Step 5 (Eq. 8): var_r = (c_u σ_u)² + (c_v σ_v)² + σ0² from the pixel variances σ_u², σ_v².
inline float ResidualVariance(const Eigen::Vector2f& c, float var_u, float var_v, double sigma0_sq) {
  return static_cast<float>(c.x() * c.x() * var_u + c.y() * c.y() * var_v + sigma0_sq);
}

// Refines the translation of prev_T_cur (rotation kept). `sigma_cur` may be empty (unit weights). Never
// returns a non-finite t_gn; on any rejection t_gn == t_raw.
GNSummary SolveTranslationGN(const DepthMap& cur, const SigmaMap& sigma_cur, const Pinhole& K_cur,
                             const DepthMap& prev, const Pinhole& K_prev, const Eigen::Isometry3d& prev_T_cur,
                             const GaussNewtonConfig& cfg, GNWorkspace* ws);

// Eq. (12): t = (1 − μ) s_edge t_raw + μ t_gn for an accepted edge, s_edge t_raw otherwise. t_gn is not
// rescaled: GN measures the translation against the stream depths, i.e. in the depth scale, and s_edge is
// exactly the factor that brings the raw translation to that scale (§5), so both terms are already in the
// same scale.
inline Eigen::Vector3d FuseTranslation(const Eigen::Vector3d& t_raw, const Eigen::Vector3d& t_gn,
                                       bool accepted, double s_edge, double mu) {
  if (!accepted) return s_edge * t_raw;
  return (1.0 - mu) * s_edge * t_raw + mu * t_gn;
}
inline Eigen::Vector3d FuseTranslation(const GNSummary& gn, double s_edge, double mu) {
  return FuseTranslation(gn.t_raw, gn.t_gn, gn.accepted(), s_edge, mu);
}

}  // namespace sure::core
