#include "runtime/network/pose.h"

#include <cmath>

namespace sure {

void decode_pose(const float* e, int height, int width, float* c2w, float* K) {
  const float i = e[3], j = e[4], k = e[5], r = e[6];
  const float two_s = 2.0f / (i * i + j * j + k * k + r * r);
  const float R[9] = {1 - two_s * (j * j + k * k), two_s * (i * j - k * r),     two_s * (i * k + j * r),
                      two_s * (i * j + k * r),     1 - two_s * (i * i + k * k), two_s * (j * k - i * r),
                      two_s * (i * k - j * r),     two_s * (j * k + i * r),     1 - two_s * (i * i + j * j)};
  for (int row = 0; row < 3; ++row) {
    for (int col = 0; col < 3; ++col) c2w[row * 4 + col] = R[row * 3 + col];
    c2w[row * 4 + 3] = e[row];
  }
  const float fy = (static_cast<float>(height) / 2.0f) / std::tan(e[7] / 2.0f);
  const float fx = (static_cast<float>(width) / 2.0f) / std::tan(e[8] / 2.0f);
  for (int n = 0; n < 9; ++n) K[n] = 0.0f;
  K[0] = fx;
  K[2] = static_cast<float>(width) / 2.0f;
  K[4] = fy;
  K[5] = static_cast<float>(height) / 2.0f;
  K[8] = 1.0f;
}

}  // namespace sure
