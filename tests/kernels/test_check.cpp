// The one precondition check of the kernels (kernels/check.h): a violated precondition throws
// std::invalid_argument "sure::kernels::KERNEL: WHAT" before any output is written, in every family.
#include <doctest/doctest.h>

#include <stdexcept>
#include <vector>

#include "kernels/attention/attention.h"
#include "kernels/check.h"
#include "kernels/conv/conv.h"
#include "kernels/gemm/gemm.h"
#include "kernels/resample/resample.h"
#include "kernels/rope/rope.h"

namespace kn = sure::kernels;

TEST_CASE("check: a failed precondition throws invalid_argument naming the kernel") {
  CHECK_NOTHROW(kn::check(true, "k", "never"));
  CHECK_THROWS_WITH_AS(kn::check(false, "some_kernel", "x must be positive"),
                       "sure::kernels::some_kernel: x must be positive", std::invalid_argument);
}

TEST_CASE("check: every kernel family reports a broken precondition through it") {
  std::vector<float> x(64, 1.0f), y(64, 0.0f);
  // resample
  CHECK_THROWS_WITH_AS(kn::resize_bilinear_align_corners(x.data(), -1, 4, 1, y.data(), 4, 4),
                       "sure::kernels::resize_bilinear_align_corners: negative size", std::invalid_argument);
  CHECK_THROWS_WITH_AS(kn::resize_bicubic_aa(x.data(), 4, 4, 1, x.data(), 2, 2),
                       "sure::kernels::resize_bicubic_aa: null or overlapping input/output",
                       std::invalid_argument);
  std::vector<uint8_t> rgb(48);
  CHECK_THROWS_WITH_AS(kn::resize_bicubic_pillow_u8(rgb.data(), 4, 4, 5, rgb.data() + 8, 2, 2),
                       "sure::kernels::resize_bicubic_pillow_u8: channels must be 1..4",
                       std::invalid_argument);
  // conv
  CHECK_THROWS_WITH_AS(kn::pack_conv2d(nullptr, nullptr, 1, 1, 3, 3, 1, 1, kn::WType::f32),
                       "sure::kernels::conv2d: pack_conv2d: null weights", std::invalid_argument);
  // rope
  std::vector<float> cs(8, 1.0f);
  CHECK_THROWS_WITH_AS(
      kn::rope_rotate_half_2d(x.data(), 1, 1, 6, 6, cs.data(), cs.data()),
      "sure::kernels::rope: rope_rotate_half_2d needs a positive head_dim divisible by 4 (got 6)",
      std::invalid_argument);
  // attention
  kn::AttentionArgs a;
  a.nq = 1;
  a.heads = 1;
  a.head_dim = 0;
  CHECK_THROWS_WITH_AS(kn::attention(a), "sure::kernels::attention: head_dim must be positive",
                       std::invalid_argument);
  // gemm
  CHECK_THROWS_WITH_AS(kn::PackedMatrix::pack(x.data(), 4, 4, 4, kn::WType::f32, 8),
                       "sure::kernels::PackedMatrix: panel width must be a multiple of 16",
                       std::invalid_argument);
  CHECK(y == std::vector<float>(64, 0.0f));  // nothing written
}
