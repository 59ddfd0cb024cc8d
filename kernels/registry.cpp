#include "kernels/registry.h"

#include <atomic>
#include <cstdlib>
#include <mutex>
#include <set>

namespace sure::kernels {
namespace {

struct Forced {
  std::mutex mu;
  std::set<std::string, std::less<>> names;
  std::atomic<bool> any{false};
  Forced() {
    if (const char* env = std::getenv("SURE_KERNELS"); env && *env) {
      std::string list = env;
      for (size_t start = 0; start <= list.size();) {
        const size_t comma = std::min(list.find(',', start), list.size());
        if (comma > start) names.insert(list.substr(start, comma - start));
        start = comma + 1;
      }
      any = !names.empty();
    }
  }
};

Forced& forced() {
  static Forced f;
  return f;
}

bool has_feature(Feature f) {
  switch (f) {
    case Feature::none:
      return true;
    case Feature::avx512_bf16:
      return cpu_features().avx512_bf16;
    case Feature::avx512_vnni:
      return cpu_features().avx512_vnni;
    case Feature::avx_vnni:
      return cpu_features().avx_vnni;
    case Feature::arm_bf16:
      return cpu_features().bf16;
    case Feature::arm_dotprod:
      return cpu_features().dotprod;
    case Feature::arm_i8mm:
      return cpu_features().i8mm;
  }
  return false;
}

}  // namespace

bool runnable(const VariantInfo& v) {
  return isa_available(v.isa) && static_cast<int>(v.isa) <= static_cast<int>(active_isa()) &&
         has_feature(v.needs);
}

Execution execution(const VariantInfo& v) {
  if (!isa_available(v.isa) || !has_feature(v.needs)) return Execution::none;
  // Every x86 feature of an emulated build is emulated (aarch64 builds are never emulated).
  if (x86_emulated() && (v.isa == Isa::avx512 || v.needs != Feature::none)) return Execution::emulated;
  return Execution::native;
}

const char* execution_name(Execution e) {
  switch (e) {
    case Execution::native:
      return "native";
    case Execution::emulated:
      return "emulated";
    case Execution::none:
      return "none";
  }
  return "?";
}

bool any_variant_forced() {
  return forced().any.load(std::memory_order_relaxed);
}

bool variant_forced(const char* name) {
  Forced& f = forced();
  std::lock_guard<std::mutex> lock(f.mu);
  return f.names.count(std::string_view(name)) != 0;
}

void force_variant(const std::string& name) {
  Forced& f = forced();
  std::lock_guard<std::mutex> lock(f.mu);
  f.names.insert(name);
  f.any = true;
}

void unforce_variant(const std::string& name) {
  Forced& f = forced();
  std::lock_guard<std::mutex> lock(f.mu);
  f.names.erase(name);
  f.any = !f.names.empty();
}

}  // namespace sure::kernels
