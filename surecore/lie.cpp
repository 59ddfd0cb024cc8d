#include "surecore/lie.h"

#include <Eigen/LU>
#include <Eigen/SVD>
#include <cmath>

namespace sure::core {
namespace {

// J_l = Σ_k ad^k / (k+1)! for any matrix Lie group (an entire series; terms decay factorially). Stops when a
// term no longer changes the sum at double precision.
template <int N>
Eigen::Matrix<double, N, N> series_left_jacobian(const Eigen::Matrix<double, N, N>& ad) {
  using Mat = Eigen::Matrix<double, N, N>;
  Mat sum = Mat::Identity();
  Mat term = Mat::Identity();
  for (int k = 1; k < 200; ++k) {
    term = (term * ad) / double(k + 1);
    sum += term;
    if (term.template lpNorm<Eigen::Infinity>() <= 1e-18 * sum.template lpNorm<Eigen::Infinity>()) break;
  }
  return sum;
}

}  // namespace

Eigen::Matrix3d hat(const Eigen::Vector3d& w) {
  Eigen::Matrix3d W;
  W << 0.0, -w.z(), w.y(), w.z(), 0.0, -w.x(), -w.y(), w.x(), 0.0;
  return W;
}

Eigen::Vector3d vee(const Eigen::Matrix3d& W) {
  return 0.5 * Eigen::Vector3d(W(2, 1) - W(1, 2), W(0, 2) - W(2, 0), W(1, 0) - W(0, 1));
}

Eigen::Matrix3d so3_exp(const Eigen::Vector3d& w) {
  const double theta2 = w.squaredNorm();
  const Eigen::Matrix3d W = hat(w);
  double a, b;  // R = I + a W + b W^2 (Rodrigues)
  if (theta2 < 1e-12) {
    a = 1.0 - theta2 / 6.0;
    b = 0.5 - theta2 / 24.0;
  } else {
    const double theta = std::sqrt(theta2);
    a = std::sin(theta) / theta;
    b = (1.0 - std::cos(theta)) / theta2;
  }
  return Eigen::Matrix3d::Identity() + a * W + b * (W * W);
}

Eigen::Vector3d so3_log(const Eigen::Matrix3d& R) {
  Eigen::Quaterniond q(R);
  q.normalize();
  if (q.w() < 0.0) q.coeffs() = -q.coeffs();
  const double n = q.vec().norm();
  // angle = 2 atan2(n, w); for small n, angle / n = 2 / w (1 − n² / (3 w²)) to second order.
  const double factor =
      n < 1e-8 ? 2.0 / q.w() * (1.0 - n * n / (3.0 * q.w() * q.w())) : 2.0 * std::atan2(n, q.w()) / n;
  return factor * q.vec();
}

Eigen::Matrix3d so3_left_jacobian(const Eigen::Vector3d& w) {
  const double theta2 = w.squaredNorm();
  const Eigen::Matrix3d W = hat(w);
  double a, b;
  if (theta2 < 1e-10) {
    a = 0.5 - theta2 / 24.0;
    b = 1.0 / 6.0 - theta2 / 120.0;
  } else {
    const double theta = std::sqrt(theta2);
    a = (1.0 - std::cos(theta)) / theta2;
    b = (theta - std::sin(theta)) / (theta2 * theta);
  }
  return Eigen::Matrix3d::Identity() + a * W + b * (W * W);
}

Eigen::Matrix3d so3_right_jacobian(const Eigen::Vector3d& w) {
  return so3_left_jacobian(-w);
}

Eigen::Matrix3d so3_left_jacobian_inverse(const Eigen::Vector3d& w) {
  const double theta2 = w.squaredNorm();
  const Eigen::Matrix3d W = hat(w);
  double c;
  if (theta2 < 1e-10) {
    c = 1.0 / 12.0 + theta2 / 720.0;
  } else {
    const double theta = std::sqrt(theta2);
    c = 1.0 / theta2 - (1.0 + std::cos(theta)) / (2.0 * theta * std::sin(theta));
  }
  return Eigen::Matrix3d::Identity() - 0.5 * W + c * (W * W);
}

Eigen::Matrix3d so3_right_jacobian_inverse(const Eigen::Vector3d& w) {
  return so3_left_jacobian_inverse(-w);
}

Eigen::Matrix3d so3_orthonormalize(const Eigen::Matrix3d& R) {
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(R, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d U = svd.matrixU();
  const Eigen::Matrix3d& V = svd.matrixV();
  if ((U * V.transpose()).determinant() < 0.0) U.col(2) = -U.col(2);
  return U * V.transpose();
}

// ---- SE(3) ----
Eigen::Isometry3d se3_exp(const Vector6d& xi) {
  const Eigen::Vector3d rho = xi.head<3>(), w = xi.tail<3>();
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = so3_exp(w);
  T.translation() = so3_left_jacobian(w) * rho;
  return T;
}

Vector6d se3_log(const Eigen::Isometry3d& T) {
  Vector6d xi;
  const Eigen::Vector3d w = so3_log(T.linear());
  xi.tail<3>() = w;
  xi.head<3>() = so3_left_jacobian_inverse(w) * T.translation();
  return xi;
}

Matrix6d se3_hat_ad(const Vector6d& xi) {
  Matrix6d ad = Matrix6d::Zero();
  const Eigen::Matrix3d W = hat(xi.tail<3>());
  ad.topLeftCorner<3, 3>() = W;
  ad.topRightCorner<3, 3>() = hat(xi.head<3>());
  ad.bottomRightCorner<3, 3>() = W;
  return ad;
}

Matrix6d se3_adjoint(const Eigen::Isometry3d& T) {
  Matrix6d Ad = Matrix6d::Zero();
  const Eigen::Matrix3d R = T.linear();
  Ad.topLeftCorner<3, 3>() = R;
  Ad.topRightCorner<3, 3>() = hat(T.translation()) * R;
  Ad.bottomRightCorner<3, 3>() = R;
  return Ad;
}

Matrix6d se3_left_jacobian(const Vector6d& xi) {
  return series_left_jacobian<6>(se3_hat_ad(xi));
}
Matrix6d se3_right_jacobian(const Vector6d& xi) {
  return series_left_jacobian<6>(se3_hat_ad(-xi));
}
Matrix6d se3_left_jacobian_inverse(const Vector6d& xi) {
  return se3_left_jacobian(xi).partialPivLu().inverse();
}
Matrix6d se3_right_jacobian_inverse(const Vector6d& xi) {
  return se3_right_jacobian(xi).partialPivLu().inverse();
}

// ---- Sim(3) ----
Eigen::Matrix4d Sim3::matrix() const {
  Eigen::Matrix4d M = Eigen::Matrix4d::Identity();
  M.topLeftCorner<3, 3>() = s * R;
  M.topRightCorner<3, 1>() = t;
  return M;
}

Eigen::Isometry3d Sim3::isometry() const {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = R;
  T.translation() = t;
  return T;
}

// W = ∫_0^1 e^{uσ} exp(u ω^) du = C I + A ω^ + B ω^2 (integrate Rodrigues against e^{uσ}):
//   C = (e^σ − 1)/σ,  A = (a σ + (1 − b) θ) / (θ c),  B = (C − ((b − 1) σ + a θ) / c) / θ²,
//   a = e^σ sin θ, b = e^σ cos θ, c = θ² + σ².
// B cancels as 1/θ² for small θ, so below θ = 0.1 the series Σ M^k/(k+1)!, M = ω^ + σ I, is summed instead.
Eigen::Matrix3d sim3_w_matrix(const Eigen::Vector3d& w, double sigma) {
  const double theta = w.norm();
  const Eigen::Matrix3d Omega = hat(w);
  if (theta < 0.1) {
    const Eigen::Matrix3d M = Omega + sigma * Eigen::Matrix3d::Identity();
    return series_left_jacobian<3>(M);
  }
  const double theta2 = theta * theta;
  const double es = std::exp(sigma);
  const double C = std::abs(sigma) < 1e-12 ? 1.0 + 0.5 * sigma : std::expm1(sigma) / sigma;
  const double a = es * std::sin(theta), b = es * std::cos(theta), c = theta2 + sigma * sigma;
  const double A = (a * sigma + (1.0 - b) * theta) / (theta * c);
  const double B = (C - ((b - 1.0) * sigma + a * theta) / c) / theta2;
  return C * Eigen::Matrix3d::Identity() + A * Omega + B * (Omega * Omega);
}

Sim3 sim3_exp(const Vector7d& xi) {
  const Eigen::Vector3d nu = xi.head<3>(), w = xi.segment<3>(3);
  const double sigma = xi[6];
  return {so3_exp(w), sim3_w_matrix(w, sigma) * nu, std::exp(sigma)};
}

Vector7d sim3_log(const Sim3& T) {
  Vector7d xi;
  const Eigen::Vector3d w = so3_log(T.R);
  const double sigma = std::log(T.s);
  xi.segment<3>(3) = w;
  xi[6] = sigma;
  xi.head<3>() = sim3_w_matrix(w, sigma).partialPivLu().solve(T.t);
  return xi;
}

Matrix7d sim3_hat_ad(const Vector7d& xi) {
  Matrix7d ad = Matrix7d::Zero();
  const Eigen::Vector3d nu = xi.head<3>();
  const Eigen::Matrix3d W = hat(xi.segment<3>(3));
  ad.block<3, 3>(0, 0) = W + xi[6] * Eigen::Matrix3d::Identity();
  ad.block<3, 3>(0, 3) = hat(nu);
  ad.block<3, 1>(0, 6) = -nu;
  ad.block<3, 3>(3, 3) = W;
  return ad;
}

Matrix7d sim3_adjoint(const Sim3& T) {
  Matrix7d Ad = Matrix7d::Zero();
  Ad.block<3, 3>(0, 0) = T.s * T.R;
  Ad.block<3, 3>(0, 3) = hat(T.t) * T.R;
  Ad.block<3, 1>(0, 6) = -T.t;
  Ad.block<3, 3>(3, 3) = T.R;
  Ad(6, 6) = 1.0;
  return Ad;
}

Matrix7d sim3_left_jacobian(const Vector7d& xi) {
  return series_left_jacobian<7>(sim3_hat_ad(xi));
}
Matrix7d sim3_right_jacobian(const Vector7d& xi) {
  return series_left_jacobian<7>(sim3_hat_ad(-xi));
}
Matrix7d sim3_left_jacobian_inverse(const Vector7d& xi) {
  return sim3_left_jacobian(xi).partialPivLu().inverse();
}
// J_r^{-1}(ξ) = (−ad)/(e^{−ad} − 1) = Σ_k B_k (−ad)^k / k! (Bernoulli numbers): I + ½ ad + Σ_{m≥1} c_{2m}
// ad^{2m}. The series converges for eigenvalues of ad below 2π; those are ±iθ and σ ± iθ (ν enters only
// off-diagonal), so for θ + |σ| < 0.5 the terms through ad^16 are exact to double precision (next term <
// 1e-19 relative). Otherwise the inverse of the summed J_r is taken.
Matrix7d sim3_right_jacobian_inverse(const Vector7d& xi) {
  if (xi.segment<3>(3).norm() + std::abs(xi[6]) < 0.5) {
    static constexpr double c[8] = {1.0 / 12.0,
                                    -1.0 / 720.0,
                                    1.0 / 30240.0,
                                    -1.0 / 1209600.0,
                                    1.0 / 47900160.0,
                                    -691.0 / 1307674368000.0,
                                    1.338253653068468e-11,
                                    -3.389680296322583e-13};
    const Matrix7d A = sim3_hat_ad(xi);
    const Matrix7d A2 = A * A;
    Matrix7d P = c[7] * A2;
    for (int k = 6; k >= 1; --k) {
      P.diagonal().array() += c[k];
      P = (A2 * P).eval();
    }
    P.diagonal().array() += c[0];
    Matrix7d J = A2 * P + 0.5 * A;
    J.diagonal().array() += 1.0;
    return J;
  }
  return sim3_right_jacobian(xi).partialPivLu().inverse();
}

}  // namespace sure::core
