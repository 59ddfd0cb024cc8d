// The opt-in kernel profile: off, nothing is recorded; on, each operator call is counted once with the FLOPs
// done inside it, and a convolution's own GEMMs (on its worker threads) belong to the convolution.
#include <doctest/doctest.h>

#include <vector>

#include "kernels/conv/conv.h"
#include "kernels/gemm/gemm.h"
#include "kernels/profile/profile.h"

using namespace sure::kernels;

namespace {

struct ProfilingOn {
  ProfilingOn() { set_profiling(true); }
  ~ProfilingOn() { set_profiling(false); }
};

const OpTotals& of(const OpProfile& p, Op op) {
  return p[static_cast<int>(op)];
}

}  // namespace

TEST_CASE("kernel profile: off records nothing, on attributes calls and FLOPs to the outermost operator") {
  const int m = 40, n = 48, k = 36;
  std::vector<float> x(size_t(m) * k, 0.5f), w(size_t(n) * k, 0.25f), y(size_t(m) * n);
  const PackedMatrix pw = PackedMatrix::pack(w.data(), k, n, k, WType::f32);
  // A 3×3 convolution 4 → 8 channels on 10×12 pixels, lowered onto GEMMs.
  std::vector<float> cw(8 * 4 * 9, 0.1f), cx(10 * 12 * 4, 1.0f), cy(10 * 12 * 8);
  const Conv2d conv = pack_conv2d(cw.data(), nullptr, 8, 4, 3, 3, 1, 1, WType::f32);

  OpProfile before = profile_snapshot();
  gemm(m, x.data(), k, pw, y.data(), n, {}, 2);
  OpProfile d = profile_delta(before, profile_snapshot());
  for (int i = 0; i < kOps; ++i) CHECK(d[i].calls == 0);

  ProfilingOn on;
  before = profile_snapshot();
  gemm(m, x.data(), k, pw, y.data(), n, {}, 2);
  conv2d(conv, cx.data(), 10, 12, cy.data(), Act::none, 2);
  d = profile_delta(before, profile_snapshot());
  CHECK(of(d, Op::gemm).calls == 1);
  CHECK(of(d, Op::gemm).flops == uint64_t(2) * m * n * k);
  CHECK(of(d, Op::conv).calls == 1);
  CHECK(of(d, Op::conv).flops == uint64_t(2) * 10 * 12 * 8 * 36);
  CHECK(of(d, Op::conv).ns > 0);
  CHECK(of(d, Op::attention).calls == 0);
}
