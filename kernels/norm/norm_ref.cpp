// Scalar references: straightforward loops, sums in double.
#include <cmath>
#include <limits>

#include "kernels/norm/norm.h"
#include "kernels/norm/norm_kernels.h"

namespace sure::kernels {
namespace detail {

void layernorm_row__ref(const float* x, int64_t dim, const float* gamma, const float* beta, float eps,
                        float* y) {
  double sum = 0;
  for (int64_t i = 0; i < dim; ++i) sum += x[i];
  const double mean = sum / static_cast<double>(dim);
  double sq = 0;
  for (int64_t i = 0; i < dim; ++i) sq += (x[i] - mean) * (x[i] - mean);
  const double rstd = 1.0 / std::sqrt(sq / static_cast<double>(dim) + eps);
  for (int64_t i = 0; i < dim; ++i) {
    double z = (x[i] - mean) * rstd;
    if (gamma) z *= gamma[i];
    if (beta) z += beta[i];
    y[i] = static_cast<float>(z);
  }
}

void softmax_row__ref(float* x, int64_t n) {
  float m = -std::numeric_limits<float>::infinity();
  for (int64_t i = 0; i < n; ++i) m = x[i] > m ? x[i] : m;
  if (m == -std::numeric_limits<float>::infinity()) {
    for (int64_t i = 0; i < n; ++i) x[i] = 0.0f;
    return;
  }
  double sum = 0;
  for (int64_t i = 0; i < n; ++i) sum += std::exp(static_cast<double>(x[i]) - m);
  for (int64_t i = 0; i < n; ++i) x[i] = static_cast<float>(std::exp(static_cast<double>(x[i]) - m) / sum);
}

}  // namespace detail

void layernorm_reference(int64_t rows, int64_t dim, const float* x, int64_t ldx, const float* gamma,
                         const float* beta, float eps, float* y, int64_t ldy) {
  for (int64_t r = 0; r < rows; ++r)
    detail::layernorm_row__ref(x + r * ldx, dim, gamma, beta, eps, y + r * ldy);
}

void softmax_reference(int64_t rows, int64_t n, float* x, int64_t ld) {
  for (int64_t r = 0; r < rows; ++r) detail::softmax_row__ref(x + r * ld, n);
}

}  // namespace sure::kernels
