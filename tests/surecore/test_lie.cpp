// SO(3) / SE(3) / Sim(3): round trips, group identities and every analytic Jacobian against central
// differences.
#include <doctest/doctest.h>

#include <cmath>
#include <random>

#include "surecore/lie.h"
#include "tests/random_data.h"

using namespace sure::core;

namespace {

constexpr double kRoundTripTol = 1e-10;  // exp/log round trips (double precision, no iteration)
constexpr double kJacobianTol = 1e-7;    // central differences with h = 1e-6: O(h²) + O(eps/h)
constexpr double kH = 1e-6;

std::mt19937 rng(1234);

Eigen::VectorXd random_vec(int n, double scale) {
  const std::vector<double> u = sure::test::uniform_values<double>(n, rng);
  return scale * Eigen::Map<const Eigen::VectorXd>(u.data(), n);
}

Eigen::Vector3d random_axis_angle(double angle) {
  Eigen::Vector3d a = random_vec(3, 1.0);
  return a.normalized() * angle;
}

// Numerical left / right Jacobians of exp: columns d/dδ log(exp(ξ+δ) exp(ξ)^{-1}) and log(exp(ξ)^{-1}
// exp(ξ+δ)).
template <int N, class Exp, class Log, class Inv, class Mul>
Eigen::Matrix<double, N, N> numeric_jacobian(const Eigen::Matrix<double, N, 1>& xi, bool left, Exp ex, Log lg,
                                             Inv inv, Mul mul) {
  Eigen::Matrix<double, N, N> J;
  const auto T0inv = inv(ex(xi));
  for (int i = 0; i < N; ++i) {
    Eigen::Matrix<double, N, 1> d = Eigen::Matrix<double, N, 1>::Zero();
    d[i] = kH;
    const auto Tp = ex(xi + d), Tm = ex(xi - d);
    const auto rp = left ? lg(mul(Tp, T0inv)) : lg(mul(T0inv, Tp));
    const auto rm = left ? lg(mul(Tm, T0inv)) : lg(mul(T0inv, Tm));
    J.col(i) = (rp - rm) / (2 * kH);
  }
  return J;
}

Eigen::Matrix4d sim3_algebra_matrix(const Vector7d& xi) {
  Eigen::Matrix4d M = Eigen::Matrix4d::Zero();
  M.topLeftCorner<3, 3>() = hat(xi.segment<3>(3)) + xi[6] * Eigen::Matrix3d::Identity();
  M.topRightCorner<3, 1>() = xi.head<3>();
  return M;
}

Vector7d sim3_algebra_vee(const Eigen::Matrix4d& M) {
  Vector7d xi;
  xi.head<3>() = M.topRightCorner<3, 1>();
  const Eigen::Matrix3d A = M.topLeftCorner<3, 3>();
  xi.segment<3>(3) = vee(A);
  xi[6] = A.trace() / 3.0;
  return xi;
}

}  // namespace

TEST_CASE("lie: hat/vee and SO(3) exp/log round trips, including near 0 and near pi") {
  const Eigen::Vector3d w(0.3, -0.2, 0.9);
  CHECK((vee(hat(w)) - w).norm() < 1e-15);
  CHECK((hat(w) * Eigen::Vector3d(1, 2, 3) - w.cross(Eigen::Vector3d(1, 2, 3))).norm() < 1e-15);
  for (double angle : {0.0, 1e-12, 1e-7, 1e-3, 0.5, 2.0, 3.0, M_PI - 1e-6, M_PI - 1e-9}) {
    CAPTURE(angle);
    const Eigen::Vector3d a = random_axis_angle(angle);
    const Eigen::Matrix3d R = so3_exp(a);
    CHECK((R.transpose() * R - Eigen::Matrix3d::Identity()).norm() < 1e-14);
    CHECK(R.determinant() == doctest::Approx(1.0).epsilon(1e-14));
    const Eigen::Matrix3d R_ref =
        Eigen::AngleAxisd(angle, angle > 0 ? a.normalized() : Eigen::Vector3d::UnitX()).toRotationMatrix();
    CHECK((R - R_ref).norm() < 1e-14);
    const Eigen::Vector3d b = so3_log(R);
    // Near π the axis is determined up to sign only when the angle is exactly π; below π it is unique.
    CHECK((b - a).norm() < (angle > 3.1 ? 1e-6 : kRoundTripTol));
  }
}

TEST_CASE("lie: SO(3) Jacobians match central differences and their closed-form inverses") {
  for (double angle : {1e-9, 1e-4, 0.3, 1.7, 3.0}) {
    CAPTURE(angle);
    const Eigen::Vector3d w = random_axis_angle(angle);
    auto ex = [](const Eigen::Vector3d& v) { return so3_exp(v); };
    auto lg = [](const Eigen::Matrix3d& R) { return so3_log(R); };
    auto inv = [](const Eigen::Matrix3d& R) { return Eigen::Matrix3d(R.transpose()); };
    auto mul = [](const Eigen::Matrix3d& A, const Eigen::Matrix3d& B) { return Eigen::Matrix3d(A * B); };
    const Eigen::Matrix3d Jl_num = numeric_jacobian<3>(w, true, ex, lg, inv, mul);
    const Eigen::Matrix3d Jr_num = numeric_jacobian<3>(w, false, ex, lg, inv, mul);
    CHECK((so3_left_jacobian(w) - Jl_num).norm() < kJacobianTol);
    CHECK((so3_right_jacobian(w) - Jr_num).norm() < kJacobianTol);
    CHECK((so3_left_jacobian(w) * so3_left_jacobian_inverse(w) - Eigen::Matrix3d::Identity()).norm() < 1e-12);
    CHECK((so3_right_jacobian(w) * so3_right_jacobian_inverse(w) - Eigen::Matrix3d::Identity()).norm() <
          1e-12);
  }
}

TEST_CASE("lie: SE(3) exp/log, adjoint, Jacobians") {
  auto ex = [](const Vector6d& v) { return se3_exp(v); };
  auto lg = [](const Eigen::Isometry3d& T) { return se3_log(T); };
  auto inv = [](const Eigen::Isometry3d& T) { return Eigen::Isometry3d(T.inverse()); };
  auto mul = [](const Eigen::Isometry3d& A, const Eigen::Isometry3d& B) { return Eigen::Isometry3d(A * B); };
  for (double scale : {1e-8, 1e-3, 0.4, 1.5}) {
    CAPTURE(scale);
    const Vector6d xi = random_vec(6, scale);
    const Eigen::Isometry3d T = se3_exp(xi);
    CHECK((se3_log(T) - xi).norm() < kRoundTripTol);
    // t = J_l(ω) ρ is the closed form; the generic SE(3) Jacobian must agree with the SO(3) one on its
    // blocks.
    CHECK((se3_left_jacobian(xi).bottomRightCorner<3, 3>() - so3_left_jacobian(xi.tail<3>())).norm() < 1e-13);
    CHECK((se3_left_jacobian(xi) - numeric_jacobian<6>(xi, true, ex, lg, inv, mul)).norm() < kJacobianTol);
    CHECK((se3_right_jacobian(xi) - numeric_jacobian<6>(xi, false, ex, lg, inv, mul)).norm() < kJacobianTol);
    CHECK((se3_left_jacobian(xi) * se3_left_jacobian_inverse(xi) - Matrix6d::Identity()).norm() < 1e-12);
    CHECK((se3_right_jacobian(xi) * se3_right_jacobian_inverse(xi) - Matrix6d::Identity()).norm() < 1e-12);
    // Ad_T: T exp(δ) T^{-1} = exp(Ad_T δ).
    const Vector6d d = random_vec(6, 0.3);
    const Eigen::Isometry3d lhs = T * se3_exp(d) * T.inverse();
    CHECK((se3_log(lhs) - se3_adjoint(T) * d).norm() < 1e-10);
  }
}

TEST_CASE("lie: Sim(3) exp/log round trips on both branches of W, composition and inverse") {
  for (double theta : {0.0, 1e-9, 1e-4, 0.0999999, 0.1, 0.1000001, 0.7, 2.5, 3.1}) {
    for (double sigma : {0.0, 1e-13, -1e-6, 0.2, -1.1, 2.3}) {
      CAPTURE(theta);
      CAPTURE(sigma);
      Vector7d xi;
      xi.head<3>() = random_vec(3, 2.0);
      xi.segment<3>(3) = theta > 0 ? random_axis_angle(theta) : Eigen::Vector3d::Zero();
      xi[6] = sigma;
      const Sim3 T = sim3_exp(xi);
      // exp via the generic matrix exponential of the 4×4 algebra element (series), independent of W's form.
      Eigen::Matrix4d M = sim3_algebra_matrix(xi), E = Eigen::Matrix4d::Identity(), term = E;
      for (int k = 1; k < 60; ++k) E += (term = term * M / k);
      CHECK((T.matrix() - E).norm() < 1e-12 * (1.0 + E.norm()));
      CHECK((sim3_log(T) - xi).norm() < kRoundTripTol);
    }
  }
  const Sim3 A = sim3_exp(random_vec(7, 0.8)), B = sim3_exp(random_vec(7, 0.8));
  CHECK(((A * B).matrix() - A.matrix() * B.matrix()).norm() < 1e-13);
  CHECK(((A * A.inverse()).matrix() - Eigen::Matrix4d::Identity()).norm() < 1e-13);
  const Eigen::Vector3d p(0.5, -1.0, 2.0);
  CHECK(((A * p) - (A.matrix() * p.homogeneous()).head<3>()).norm() < 1e-13);
}

TEST_CASE("lie: Sim(3) ad, adjoint and Jacobians against central differences") {
  auto ex = [](const Vector7d& v) { return sim3_exp(v); };
  auto lg = [](const Sim3& T) { return sim3_log(T); };
  auto inv = [](const Sim3& T) { return T.inverse(); };
  auto mul = [](const Sim3& A, const Sim3& B) { return A * B; };
  for (double scale : {1e-8, 1e-3, 0.3, 1.2}) {
    CAPTURE(scale);
    const Vector7d xi = random_vec(7, scale), x2 = random_vec(7, 0.5);
    // ad_ξ1 ξ2 = vee([ξ1^, ξ2^]).
    const Eigen::Matrix4d M1 = sim3_algebra_matrix(xi), M2 = sim3_algebra_matrix(x2);
    CHECK((sim3_hat_ad(xi) * x2 - sim3_algebra_vee(M1 * M2 - M2 * M1)).norm() < 1e-14);
    CHECK((sim3_left_jacobian(xi) - numeric_jacobian<7>(xi, true, ex, lg, inv, mul)).norm() < kJacobianTol);
    CHECK((sim3_right_jacobian(xi) - numeric_jacobian<7>(xi, false, ex, lg, inv, mul)).norm() < kJacobianTol);
    CHECK((sim3_left_jacobian(xi) * sim3_left_jacobian_inverse(xi) - Matrix7d::Identity()).norm() < 1e-12);
    CHECK((sim3_right_jacobian(xi) * sim3_right_jacobian_inverse(xi) - Matrix7d::Identity()).norm() < 1e-12);
    const Sim3 T = sim3_exp(xi);
    const Vector7d d = random_vec(7, 0.3);
    CHECK((sim3_log(T * sim3_exp(d) * T.inverse()) - sim3_adjoint(T) * d).norm() < 1e-10);
  }
}

TEST_CASE("lie: the Bernoulli series of J_r^{-1} agrees with the inverted J_r on both sides of its switch") {
  for (double rho : {0.1, 0.4999, 0.5001, 0.9}) {
    CAPTURE(rho);
    Vector7d xi;
    xi.head<3>() = random_vec(3, 5.0);  // a large translation part must not matter
    xi.segment<3>(3) = random_axis_angle(0.7 * rho);
    xi[6] = -0.3 * rho;
    const Matrix7d lu = sim3_right_jacobian(xi).partialPivLu().inverse();
    CHECK((sim3_right_jacobian_inverse(xi) - lu).norm() < 1e-12 * lu.norm());
  }
}
