// The kernel registry: every family lists its variants once, in one table, best first and the scalar
// reference last. That one list drives
//   - dispatch: the first variant runnable at the active ISA level (kernels/cpu.h) that accepts the call,
//     unless a variant of the family is forced;
//   - the tests: every runnable variant against the scalar reference (tests/kernels);
//   - `suremap bench kernels`: a row per variant.
// Adding an ISA is adding entries to the tables, nothing else.
//
// A variant needs an ISA level and optionally one extra CPU feature (AVX512-BF16, AVX512-VNNI or AVX-VNNI; or
// FEAT_BF16, FEAT_DotProd or FEAT_I8MM on aarch64).
// It is runnable when its level is compiled in, at most the active level, and the CPU has the feature. Names
// follow XNNPACK's what__how convention ("f32_gemm_6x16__avx2") and are unique across families.
//
// Forcing: force_variant(name) (tests, benchmarks) or SURE_KERNELS=name,name,... (users, read once at start)
// makes the family whose table holds that name use it wherever it is runnable and accepts the call.
#pragma once

#include <cstdint>
#include <span>
#include <string>

#include "kernels/cpu.h"

namespace sure::kernels {

enum class Feature : uint8_t { none, avx512_bf16, avx512_vnni, avx_vnni, arm_bf16, arm_dotprod, arm_i8mm };

struct VariantInfo {
  const char* name;
  Isa isa;  // lowest ISA level that runs it
  Feature needs = Feature::none;
};

// Level compiled in, <= the active level, and the CPU has `needs`.
bool runnable(const VariantInfo& v);

// How this build runs `v` on this machine at any level: on the CPU's own instructions, emulated (an
// AVX-512, BF16 or VNNI variant of a SURE_AVX512_EMU build, kernels/cpu.h), or not at all (its level is
// not compiled in or the CPU lacks its level or feature).
enum class Execution { native, emulated, none };
Execution execution(const VariantInfo& v);
const char* execution_name(Execution e);  // "native", "emulated", "none"

// The forced names: SURE_KERNELS at start, then force_variant / unforce_variant.
bool any_variant_forced();  // one relaxed load
bool variant_forced(const char* name);
void force_variant(const std::string& name);
void unforce_variant(const std::string& name);

// Forces one variant for the lifetime of the guard (tests and benchmarks).
class ScopedVariant {
 public:
  explicit ScopedVariant(std::string name) : name_(std::move(name)) { force_variant(name_); }
  ~ScopedVariant() { unforce_variant(name_); }
  ScopedVariant(const ScopedVariant&) = delete;
  ScopedVariant& operator=(const ScopedVariant&) = delete;

 private:
  std::string name_;
};

// The variant a call runs: a forced one that is runnable and accepts the call, else the first runnable one
// that accepts it; null when none does (callers then use their reference). V has a member `info`.
template <class V, class Accepts>
const V* select_variant(std::span<const V> table, Accepts accepts) {
  if (any_variant_forced())
    for (const V& v : table)
      if (variant_forced(v.info.name) && runnable(v.info) && accepts(v)) return &v;
  for (const V& v : table)
    if (runnable(v.info) && accepts(v)) return &v;
  return nullptr;
}

template <class V>
const V* select_variant(std::span<const V> table) {
  return select_variant(table, [](const V&) { return true; });
}

// Table entries of ISA levels compiled in: SURE_IF_AVX512({...}) expands to `{...},` when the AVX-512 kernels
// are built and to nothing otherwise (likewise AVX2 and NEON), so a table lists its variants without #if
// blocks.
#if defined(SURE_KERNELS_AVX512)
#define SURE_IF_AVX512(...) __VA_ARGS__,
#else
#define SURE_IF_AVX512(...)
#endif
#if defined(SURE_KERNELS_AVX2)
#define SURE_IF_AVX2(...) __VA_ARGS__,
#else
#define SURE_IF_AVX2(...)
#endif
#if defined(SURE_KERNELS_NEON)
#define SURE_IF_NEON(...) __VA_ARGS__,
#else
#define SURE_IF_NEON(...)
#endif

// The variant type of the families whose variants are one function each.
template <class Fn>
struct FnVariant {
  VariantInfo info;
  Fn fn;
};

// The selected function of a one-function family whose table ends with an always-runnable reference.
template <class Fn>
Fn select_fn(std::span<const FnVariant<Fn>> table) {
  return select_variant(table)->fn;
}

}  // namespace sure::kernels
