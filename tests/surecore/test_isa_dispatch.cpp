// surecore's hand-vectorised loops (the block update of the pose-graph factorisation, the Hamming matrix of
// feature matching) dispatch through the kernels' registry and ISA level: every runnable variant against the
// reference, the level choosing the variant (set_isa, and SURE_ISA in a child process), and a factorisation
// at the scalar level being the reference's, bit for bit, and the AVX2 one's within its rounding.
#include <doctest/doctest.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <random>
#include <string>

#include "kernels/cpu.h"
#include "kernels/registry.h"
#include "surecore/block_lm.h"
#include "surecore/features_hamming.h"

using namespace sure::core;
namespace kn = sure::kernels;

namespace {

struct IsaScope {  // restores the level that was active when it was created
  kn::Isa saved = kn::active_isa();
  ~IsaScope() { kn::set_isa(saved); }
};

bool ends_with(const std::string& s, const std::string& tail) {
  return s.size() >= tail.size() && s.compare(s.size() - tail.size(), tail.size(), tail) == 0;
}

template <int D>
void check_variants_match_reference() {
  CAPTURE(D);
  std::mt19937 rng(D);
  std::uniform_real_distribution<double> u(-1, 1);
  double A[D * D], B[D * D], C0[D * D], Cref[D * D], C[D * D];
  for (int i = 0; i < D * D; ++i) A[i] = u(rng), B[i] = u(rng), C0[i] = 4 * u(rng);
  const auto variants = SubtractABtVariants<D>();
  REQUIRE(ends_with(variants.back().info.name, "__scalar"));
  std::memcpy(Cref, C0, sizeof C0);
  variants.back().fn(Cref, A, B);
  int runs = 0;
  for (const auto& v : variants) {
    if (!kn::isa_available(v.info.isa)) continue;
    CAPTURE(v.info.name);
    ++runs;
    std::memcpy(C, C0, sizeof C0);
    v.fn(C, A, B);
    // Column-major: C(r, c) −= Σ_k A(r, k) B(c, k). Both variants are within D·eps·(|C| + Σ|a||b|) of the
    // exact value.
    for (int c = 0; c < D; ++c)
      for (int r = 0; r < D; ++r) {
        double mag = std::abs(C0[r + D * c]);
        for (int k = 0; k < D; ++k) mag += std::abs(A[r + D * k] * B[c + D * k]);
        CHECK(std::abs(C[r + D * c] - Cref[r + D * c]) <=
              2 * D * std::numeric_limits<double>::epsilon() * mag);
      }
  }
  CHECK(runs >= 1);
}

// x = (H + λ|diag H|)⁻¹ g on a ring of 24 nodes with chords (node 0 fixed), D = 7.
Eigen::VectorXd solve_ring() {
  constexpr int D = 7, n = 24;
  using Block = Eigen::Matrix<double, D, D>;
  using Vec = Eigen::Matrix<double, D, 1>;
  std::vector<std::pair<int, int>> pairs;
  for (int k = 0; k < n; ++k) pairs.emplace_back(k, (k + 1) % n);
  for (int k = 0; k + 7 < n; k += 3) pairs.emplace_back(k, k + 7);
  std::vector<bool> fixed(n, false);
  fixed[0] = true;
  BlockSparseSystem<D> sys;
  sys.Build(pairs, fixed);
  sys.SetZero();
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(-1, 1);
  auto random_block = [&] {
    Block b;
    for (int i = 0; i < D * D; ++i) b.data()[i] = u(rng);
    return b;
  };
  for (size_t e = 0; e < pairs.size(); ++e) {
    const Block Ji = random_block(), Jj = random_block();
    Vec r;
    for (int i = 0; i < D; ++i) r[i] = u(rng);
    sys.AddPair(e, Ji.transpose() * Ji, Ji.transpose() * Jj, Jj.transpose() * Jj, Ji.transpose() * r,
                Jj.transpose() * r);
  }
  sys.FinishAssembly();
  REQUIRE(sys.Factorize(1e-3));
  return sys.Solve(sys.g());
}

}  // namespace

TEST_CASE("block update: every runnable variant matches the reference") {
  check_variants_match_reference<3>();
  check_variants_match_reference<6>();
  check_variants_match_reference<7>();
}

TEST_CASE("block update and Hamming matrix: the ISA level chooses the variant") {
  IsaScope scope;
  REQUIRE(kn::set_isa(kn::Isa::scalar));
  CHECK(std::string(SelectSubtractABt<1>().info.name) == "f64_subtract_abt_1x1__scalar");
  CHECK(std::string(SelectSubtractABt<3>().info.name) == "f64_subtract_abt_3x3__scalar");
  CHECK(std::string(SelectSubtractABt<6>().info.name) == "f64_subtract_abt_6x6__scalar");
  CHECK(std::string(SelectSubtractABt<7>().info.name) == "f64_subtract_abt_7x7__scalar");
  CHECK(std::string(SelectHammingMatrix().info.name) == "u16_hamming256_matrix__scalar");
  if (kn::isa_available(kn::Isa::avx2)) {
    REQUIRE(kn::set_isa(kn::Isa::avx2));
    CHECK(std::string(SelectSubtractABt<7>().info.name) == "f64_subtract_abt_7x7__avx2");
    CHECK(std::string(SelectSubtractABt<3>().info.name) == "f64_subtract_abt_3x3__avx2");
    CHECK(std::string(SelectSubtractABt<1>().info.name) == "f64_subtract_abt_1x1__scalar");
    CHECK(std::string(SelectHammingMatrix().info.name) == "u16_hamming256_matrix__avx2");
  } else {
    MESSAGE("SKIP: the AVX2 variants (no AVX2 level here)");
  }
}

TEST_CASE(
    "block update: at the scalar level a factorisation is the reference's; AVX2 agrees within rounding") {
  IsaScope scope;
  const Eigen::VectorXd best = solve_ring();
  REQUIRE(kn::set_isa(kn::Isa::scalar));
  const Eigen::VectorXd scalar = solve_ring();
  kn::set_isa(scope.saved);
  Eigen::VectorXd forced;
  {
    kn::ScopedVariant ref("f64_subtract_abt_7x7__scalar");
    forced = solve_ring();
  }
  REQUIRE(scalar.size() == forced.size());
  CHECK(std::memcmp(scalar.data(), forced.data(), sizeof(double) * scalar.size()) == 0);
  // The two variants round differently (FMA); the factorisation's backward error bounds the difference.
  CHECK((best - scalar).norm() <= 1e-9 * scalar.norm());
}

TEST_CASE("Hamming matrix: every runnable variant gives the reference's counts") {
  std::mt19937_64 rng(5);
  std::vector<BinaryDescriptor> a(37), b(29);
  for (auto& d : a) d = {rng(), rng(), rng(), rng()};
  for (auto& d : b) d = {rng(), rng(), rng(), rng()};
  const auto variants = HammingMatrixVariants();
  std::vector<uint16_t> ref(a.size() * b.size()), got(ref.size());
  variants.back().fn(a.data(), a.size(), b.data(), b.size(), ref.data());
  CHECK(ref[3 * b.size() + 5] == std::popcount(a[3][0] ^ b[5][0]) + std::popcount(a[3][1] ^ b[5][1]) +
                                     std::popcount(a[3][2] ^ b[5][2]) + std::popcount(a[3][3] ^ b[5][3]));
  for (const auto& v : variants) {
    if (!kn::isa_available(v.info.isa)) continue;
    CAPTURE(v.info.name);
    v.fn(a.data(), a.size(), b.data(), b.size(), got.data());
    CHECK(got == ref);
  }
}

// Run by the next case in a child process with SURE_ISA=scalar; on its own it checks nothing.
TEST_CASE("isa dispatch: the level SURE_ISA sets reaches surecore") {
  const char* env = std::getenv("SURE_ISA");
  if (!env || std::strcmp(env, "scalar") != 0) return;
  CHECK(kn::active_isa() == kn::Isa::scalar);
  CHECK(std::string(SelectSubtractABt<7>().info.name) == "f64_subtract_abt_7x7__scalar");
  CHECK(std::string(SelectSubtractABt<6>().info.name) == "f64_subtract_abt_6x6__scalar");
  CHECK(std::string(SelectSubtractABt<3>().info.name) == "f64_subtract_abt_3x3__scalar");
  CHECK(std::string(SelectHammingMatrix().info.name) == "u16_hamming256_matrix__scalar");
}

TEST_CASE("isa dispatch: SURE_ISA=scalar selects surecore's scalar variants (child process)") {
  const std::string cmd = std::string("SURE_ISA=scalar ") + SURE_BIN_DIR +
                          "/test_surecore -tc='isa dispatch: the level SURE_ISA sets*' 2>&1";
  FILE* p = popen(cmd.c_str(), "r");
  REQUIRE(p != nullptr);
  std::string out;
  char buf[512];
  while (size_t n = std::fread(buf, 1, sizeof buf, p)) out.append(buf, n);
  const int status = pclose(p);
  INFO(out);
  CHECK(status == 0);
  CHECK(out.find("test cases: 1 | 1 passed | 0 failed") != std::string::npos);
  CHECK(out.find("assertions: 5 | 5 passed") != std::string::npos);
}
