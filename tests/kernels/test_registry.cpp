// The kernel registry: every family's table is well formed (unique names across families, the scalar
// reference last and always runnable, the SIMD levels in order), each ISA level selects a variant of its
// own level in every family (so the suites' loops over levels cover every variant of the one-function
// families), and forcing by name reaches the dispatch.
#include <doctest/doctest.h>

#include <cstdio>
#include <cstdlib>
#include <set>
#include <string>
#include <vector>

#include "kernels/activation/activation_kernels.h"
#include "kernels/attention/attention_kernels.h"
#include "kernels/gemm/gemm_kernels.h"
#include "kernels/math/vmath_arrays.h"
#include "kernels/norm/norm_kernels.h"
#include "kernels/registry.h"
#include "kernels/resample/resample_kernels.h"
#include "kernels/rope/rope_kernels.h"
#include "tests/kernels/isa_scope.h"

namespace sk = sure::kernels;

namespace {

struct Family {
  std::string name;
  std::vector<sk::VariantInfo> variants;
};

template <class V>
Family family(const char* name, std::span<const V> table) {
  Family f{name, {}};
  for (const V& v : table) f.variants.push_back(v.info);
  return f;
}

std::vector<Family> one_function_families() {
  return {family("activation", sk::activation_variants()),
          family("layernorm", sk::layernorm_variants()),
          family("softmax", sk::softmax_variants()),
          family("rope_rotate_half_2d", sk::rope_rotate_half_2d_variants()),
          family("rope_interleaved", sk::rope_interleaved_variants()),
          family("bilinear_row", sk::bilinear_row_variants()),
          family("vmath_map", sk::vmath_map_variants())};
}

std::vector<Family> all_families() {
  auto out = one_function_families();
  out.push_back(family("attention", sk::attention_variants()));
  out.push_back(family("gemm", sk::gemm_variants()));
  return out;
}

}  // namespace

TEST_CASE("registry: names unique across families, scalar reference last, levels descending") {
  std::set<std::string> names;
  for (const Family& f : all_families()) {
    CAPTURE(f.name);
    REQUIRE(!f.variants.empty());
    CHECK(f.variants.back().isa == sk::Isa::scalar);
    CHECK(sk::runnable(f.variants.back()));
    for (const sk::VariantInfo& v : f.variants) {
      CAPTURE(v.name);
      CHECK(names.insert(v.name).second);
      const std::string n = v.name;
      CHECK(n.find("__") != std::string::npos);                               // what__how
      CHECK(n.substr(n.rfind("__") + 2).rfind(sk::isa_name(v.isa), 0) == 0);  // the suffix names the level
    }
  }
}

TEST_CASE("registry: every level selects its own variant in every one-function family") {
  sure::test::IsaScope guard;
  for (sk::Isa isa : sure::test::available_isas()) {
    REQUIRE(sk::set_isa(isa));
    CAPTURE(sk::isa_name(isa));
    for (const Family& f : one_function_families()) {
      CAPTURE(f.name);
      const sk::VariantInfo* first = nullptr;
      for (const sk::VariantInfo& v : f.variants)
        if (!first && sk::runnable(v)) first = &v;
      REQUIRE(first);
      CHECK(first->isa == isa);
    }
  }
}

template <class V>
const V* first_runnable(std::span<const V> table) {
  for (const V& v : table)
    if (sk::runnable(v.info)) return &v;
  return nullptr;
}

TEST_CASE("registry: a forced variant is selected while runnable; unforced, the first runnable again") {
  const auto table = sk::layernorm_variants();
  const auto& ref = table.back();
  const auto* best = first_runnable(table);
  CHECK(sk::select_variant(table) == best);
  {
    sk::ScopedVariant force(ref.info.name);
    CHECK(sk::any_variant_forced());
    CHECK(sk::select_variant(table) == &ref);
    const auto rope = sk::rope_interleaved_variants();
    CHECK(sk::select_variant(rope) == first_runnable(rope));  // other families are not affected
  }
  CHECK_FALSE(sk::any_variant_forced());
  CHECK(sk::select_variant(table) == best);
  if (best != &ref) {  // forcing a variant above the active level has no effect
    sure::test::IsaScope guard;
    REQUIRE(sk::set_isa(sk::Isa::scalar));
    sk::ScopedVariant force(best->info.name);
    CHECK(sk::select_variant(table) == &ref);
  }
}

TEST_CASE("cpu: the detected features are the ones SURE_TEST_EXPECT_FEATURES names (emulated CPUs in CI)") {
  const char* want = std::getenv("SURE_TEST_EXPECT_FEATURES");
  if (!want) {
    std::printf("SKIP: SURE_TEST_EXPECT_FEATURES not set, feature detection not compared\n");
    return;
  }
  const sk::CpuFeatures& f = sk::cpu_features();
  std::string got;
  for (const auto& [on, name] : {std::pair{f.avx2_fma, "avx2"},
                                 {f.avx512, "avx512"},
                                 {f.avx512_bf16, "avx512_bf16"},
                                 {f.avx512_vnni, "avx512_vnni"},
                                 {f.avx_vnni, "avx_vnni"},
                                 {f.neon, "neon"},
                                 {f.dotprod, "dotprod"},
                                 {f.bf16, "bf16"},
                                 {f.i8mm, "i8mm"}})
    if (on) got += (got.empty() ? "" : ",") + std::string(name);
  CHECK(got == std::string(want));
  // A variant that needs a feature the CPU lacks is never runnable (the optional paths are not taken).
  for (const Family& fam : all_families())
    for (const sk::VariantInfo& v : fam.variants)
      if ((v.needs == sk::Feature::arm_bf16 && !f.bf16) ||
          (v.needs == sk::Feature::avx512_bf16 && !f.avx512_bf16) ||
          (v.needs == sk::Feature::avx512_vnni && !f.avx512_vnni) ||
          (v.needs == sk::Feature::avx_vnni && !f.avx_vnni) ||
          (v.needs == sk::Feature::arm_dotprod && !f.dotprod) ||
          (v.needs == sk::Feature::arm_i8mm && !f.i8mm))
        CHECK_FALSE(sk::runnable(v));
}

// How each variant runs here (kernels/registry.h). In an emulated build (SURE_AVX512_EMU) every AVX-512, BF16
// and VNNI variant is emulated; SURE_TEST_EXPECT_EMULATED=1 (.ci/test-avx512-emu) requires that build and
// that every such variant is then runnable at the AVX-512 level, so that the suites below cover them.
TEST_CASE("registry: every variant runs natively, emulated or not at all, as the build and CPU say") {
  const bool expect_emulated = std::getenv("SURE_TEST_EXPECT_EMULATED") != nullptr;
  if (expect_emulated) REQUIRE(sk::x86_emulated());
  int counts[3] = {};
  std::string emulated;
  for (const Family& fam : all_families())
    for (const sk::VariantInfo& v : fam.variants) {
      CAPTURE(v.name);
      const sk::Execution how = sk::execution(v);
      ++counts[static_cast<int>(how)];
      if (v.isa == sk::Isa::scalar) CHECK(how == sk::Execution::native);
      // AVX-512, or an x86 feature beyond a level (AVX512-BF16, VNNI)
      const bool x86_simd_extension =
          v.isa == sk::Isa::avx512 || (v.isa == sk::Isa::avx2 && v.needs != sk::Feature::none);
      if (how != sk::Execution::none)
        CHECK((how == sk::Execution::emulated) == (sk::x86_emulated() && x86_simd_extension));
      if (expect_emulated && x86_simd_extension) {
        CHECK(how == sk::Execution::emulated);
        sure::test::IsaScope guard;
        REQUIRE(sk::set_isa(sk::Isa::avx512));
        CHECK(sk::runnable(v));
      }
      if (how == sk::Execution::emulated) emulated += (emulated.empty() ? "" : " ") + std::string(v.name);
    }
  std::printf("registry: %d variants native, %d emulated (%s), %d not here\n", counts[0], counts[1],
              emulated.empty() ? "-" : emulated.c_str(), counts[2]);
}
