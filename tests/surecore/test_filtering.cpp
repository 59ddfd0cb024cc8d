// Dense-point filtering (Eq. 4): percentile over the valid mask, threshold, stride, degenerate maps.
#include <doctest/doctest.h>

#include <cmath>
#include <limits>
#include <random>

#include "surecore/filtering.h"

using namespace sure::core;

namespace {
constexpr int kW = 64, kH = 48;
const Pinhole kK{60.0, 60.0, 31.5, 23.5};
}  // namespace

TEST_CASE("filtering removes injected outliers marked uncertain") {
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> unif(0.0f, 1.0f);
  std::vector<float> depth(kW * kH), su(kW * kH), sv(kW * kH);
  std::vector<bool> outlier(kW * kH, false);
  int n_out = 0;
  for (int i = 0; i < kW * kH; ++i) {
    depth[i] = 2.0f + 0.5f * unif(rng);
    su[i] = sv[i] = std::log(0.5f + 0.5f * unif(rng));  // σ² in [0.5, 1] px²
    if (unif(rng) < 0.08f) {                            // 8 % outliers: wrong depth, high σ
      outlier[i] = true;
      depth[i] *= 3.0f;
      su[i] = sv[i] = std::log(50.0f + 50.0f * unif(rng));
      ++n_out;
    }
  }
  // A few invalid pixels (NaN, zero, negative) are never valid and never counted.
  depth[5] = std::numeric_limits<float>::quiet_NaN();
  depth[6] = 0.0f;
  depth[7] = -1.0f;
  const int n_valid = kW * kH - 3;
  FilterConfig cfg;
  cfg.stride = 1;
  cfg.drop_fraction = 0.10;  // 7-Scenes protocol
  FilterWorkspace ws;
  std::vector<Eigen::Vector3f> pts;
  std::vector<int> pix;
  const FilterSummary s =
      FilterPoints({depth.data(), kW, kH, kW}, {su.data(), sv.data(), kW}, kK, cfg, &ws, &pts, &pix);
  REQUIRE(s.ok);
  CHECK(s.valid == n_valid);
  // 10 % of the valid pixels dropped (± the quantile's rounding), and those are the outliers first.
  CHECK(std::abs(s.kept - 0.9 * n_valid) <= 2);
  int kept_out = 0;
  for (int i : pix) kept_out += outlier[i];
  CHECK(kept_out == 0);
  // Back-projection is exact.
  for (size_t k = 0; k < pix.size(); k += 97) {
    const int x = pix[k] % kW, y = pix[k] / kW;
    CHECK((pts[k] - kK.Unproject(x, y, depth[pix[k]]).cast<float>()).norm() < 1e-5f);
  }
  SUBCASE("threshold and stride") {
    FilterConfig t = cfg;
    t.drop_fraction = 0.0;
    t.max_sigma = 3.0;  // σ_geo = sqrt(2 σ²) ≤ 1.42 px for inliers, ≥ 10 px for outliers
    t.stride = 2;
    const FilterSummary s2 =
        FilterPoints({depth.data(), kW, kH, kW}, {su.data(), sv.data(), kW}, kK, t, &ws, &pts, &pix);
    int expect = 0;
    for (int y = 0; y < kH; y += 2)
      for (int x = 0; x < kW; x += 2) {
        const int i = y * kW + x;
        expect += !outlier[i] && std::isfinite(depth[i]) && depth[i] > 0.0f;
      }
    CHECK(s2.kept == expect);
    for (int i : pix) CHECK((i % kW) % 2 == 0);
  }
  SUBCASE("no uncertainty: only validity and stride") {
    const FilterSummary s3 = FilterPoints({depth.data(), kW, kH, kW}, {}, kK, cfg, &ws, &pts);
    // Outlier depths (×3 of ≤ 2.5 m) stay below the 10 m limit, so all valid pixels are kept.
    CHECK(s3.kept == n_valid);
  }
}

TEST_CASE("filtering degenerate maps") {
  std::vector<float> depth(kW * kH, 0.0f);
  FilterWorkspace ws;
  std::vector<Eigen::Vector3f> pts;
  const FilterSummary s = FilterPoints({depth.data(), kW, kH, kW}, {}, kK, FilterConfig{}, &ws, &pts);
  CHECK_FALSE(s.ok);
  CHECK(s.valid == 0);
  CHECK(pts.empty());
  CHECK(std::string(s.reason) == "no pixel with a valid depth");
  const FilterSummary e = FilterPoints({}, {}, kK, FilterConfig{}, &ws, &pts);
  CHECK_FALSE(e.ok);
}
