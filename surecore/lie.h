// Lie groups of rigid and similarity motions: SO(3), SE(3), Sim(3). Exp/log, hat/vee, adjoints, left and
// right Jacobians, composition and inverse (Sophus conventions, Eigen types at the API).
//
// Tangent orderings (translation part first, as in Sophus):
//   so(3):  ω ∈ R^3
//   se(3):  ξ = (ρ, ω) ∈ R^6           exp(ξ) = [exp(ω) | J_l(ω) ρ]
//   sim(3): ξ = (ν, ω, σ) ∈ R^7        exp(ξ) = [e^σ exp(ω) | W(ω, σ) ν],  W = Σ_k (ω^ + σ I)^k / (k+1)!
// Jacobians follow the usual definitions
//   exp(ξ + δ) ≈ exp(J_l(ξ) δ) exp(ξ) ≈ exp(ξ) exp(J_r(ξ) δ),   J_r(ξ) = J_l(−ξ),
//   T exp(δ) T^{-1} = exp(Ad_T δ).
// A Sim3 maps a point p to s R p + t; frames in variable names read `a_T_b` (maps b coordinates to a).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cmath>

namespace sure::core {

using Vector6d = Eigen::Matrix<double, 6, 1>;
using Vector7d = Eigen::Matrix<double, 7, 1>;
using Matrix6d = Eigen::Matrix<double, 6, 6>;
using Matrix7d = Eigen::Matrix<double, 7, 7>;

// ---- SO(3) ----
Eigen::Matrix3d hat(const Eigen::Vector3d& w);  // w^ (skew-symmetric), w^ v = w × v
Eigen::Vector3d vee(const Eigen::Matrix3d& W);  // inverse of hat (uses the antisymmetric part)
Eigen::Matrix3d so3_exp(const Eigen::Vector3d& w);
Eigen::Vector3d so3_log(const Eigen::Matrix3d& R);  // |ω| ∈ [0, π], robust near 0 and π
Eigen::Matrix3d so3_left_jacobian(const Eigen::Vector3d& w);
Eigen::Matrix3d so3_right_jacobian(const Eigen::Vector3d& w);
Eigen::Matrix3d so3_left_jacobian_inverse(const Eigen::Vector3d& w);
Eigen::Matrix3d so3_right_jacobian_inverse(const Eigen::Vector3d& w);
// Nearest rotation (polar decomposition via SVD); used to clean accumulated round-off.
Eigen::Matrix3d so3_orthonormalize(const Eigen::Matrix3d& R);

// ---- SE(3) (Eigen::Isometry3d) ----
Eigen::Isometry3d se3_exp(const Vector6d& xi);
Vector6d se3_log(const Eigen::Isometry3d& T);
Matrix6d se3_hat_ad(const Vector6d& xi);           // ad_ξ (6×6), [ξ1, ξ2] = ad_ξ1 ξ2
Matrix6d se3_adjoint(const Eigen::Isometry3d& T);  // Ad_T = [[R, t^ R], [0, R]]
Matrix6d se3_left_jacobian(const Vector6d& xi);
Matrix6d se3_right_jacobian(const Vector6d& xi);
Matrix6d se3_left_jacobian_inverse(const Vector6d& xi);
Matrix6d se3_right_jacobian_inverse(const Vector6d& xi);

// ---- Sim(3) ----
struct Sim3 {
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  Eigen::Vector3d t = Eigen::Vector3d::Zero();
  double s = 1.0;

  Sim3() = default;
  Sim3(const Eigen::Matrix3d& R_, const Eigen::Vector3d& t_, double s_ = 1.0) : R(R_), t(t_), s(s_) {}
  explicit Sim3(const Eigen::Isometry3d& T) : R(T.linear()), t(T.translation()), s(1.0) {}
  static Sim3 Identity() { return {}; }

  Sim3 operator*(const Sim3& o) const { return {R * o.R, s * (R * o.t) + t, s * o.s}; }
  Eigen::Vector3d operator*(const Eigen::Vector3d& p) const { return s * (R * p) + t; }
  Sim3 inverse() const {
    const Eigen::Matrix3d Rt = R.transpose();
    return {Rt, -(Rt * t) / s, 1.0 / s};
  }
  Eigen::Matrix4d matrix() const;  // [[s R, t], [0, 1]]
  // The rigid part with the scale dropped (R, t).
  Eigen::Isometry3d isometry() const;
  // Every entry finite and a positive scale (the test every Sim(3) input passes).
  bool IsValid() const { return R.allFinite() && t.allFinite() && std::isfinite(s) && s > 0; }
};

Sim3 sim3_exp(const Vector7d& xi);
Vector7d sim3_log(const Sim3& T);
Matrix7d sim3_hat_ad(const Vector7d& xi);  // ad_ξ = [[ω^ + σI, ν^, −ν], [0, ω^, 0], [0, 0, 0]]
Matrix7d sim3_adjoint(const Sim3& T);      // Ad_T = [[sR, t^ R, −t], [0, R, 0], [0, 0, 1]]
Matrix7d sim3_left_jacobian(const Vector7d& xi);
Matrix7d sim3_right_jacobian(const Vector7d& xi);
Matrix7d sim3_left_jacobian_inverse(const Vector7d& xi);
Matrix7d sim3_right_jacobian_inverse(const Vector7d& xi);
// W(ω, σ) of the exp map above (closed form; series near ω = 0).
Eigen::Matrix3d sim3_w_matrix(const Eigen::Vector3d& w, double sigma);

}  // namespace sure::core
