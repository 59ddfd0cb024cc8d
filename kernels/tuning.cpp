#include "kernels/tuning.h"

#include <charconv>
#include <map>
#include <mutex>
#include <sstream>
#include <string_view>

namespace sure::kernels {
namespace {

struct Overrides {
  std::mutex mu;
  std::map<std::string, GemmBlocking, std::less<>> blocking;
};

Overrides& overrides() {
  static Overrides o;
  return o;
}

const GemmVariant* find_variant(std::string_view name) {
  for (const GemmVariant& v : gemm_variants())
    if (name == v.info.name) return &v;
  return nullptr;
}

std::string check_blocking(const GemmVariant& v, GemmBlocking b) {
  if (b.kc < 16 || b.kc > 8192 || (v.type == WType::bf16 && b.kc % 2) ||
      (v.type == WType::q8 && b.kc % kQ8Block))
    return "kc must be in 16..8192" + std::string(v.type == WType::bf16 ? " and even"
                                                  : v.type == WType::q8 ? " and a multiple of 32"
                                                                        : "");
  if (b.mc < v.mr || b.mc > 4096 || b.mc % v.mr)
    return "mc must be a multiple of " + std::to_string(v.mr) + " up to 4096";
  if (b.nc < v.panel || b.nc > 8192 || b.nc % v.panel)
    return "nc must be a multiple of " + std::to_string(v.panel) + " up to 8192";
  return "";
}

// "key=value" with an integer value.
bool parse_field(std::string_view word, std::string_view key, int* out) {
  if (word.size() <= key.size() + 1 || word.substr(0, key.size()) != key || word[key.size()] != '=')
    return false;
  const char* first = word.data() + key.size() + 1;
  const char* last = word.data() + word.size();
  auto [ptr, ec] = std::from_chars(first, last, *out);
  return ec == std::errc() && ptr == last;
}

}  // namespace

GemmBlocking gemm_blocking(const GemmVariant& v) {
  Overrides& o = overrides();
  std::lock_guard<std::mutex> lock(o.mu);
  if (o.blocking.empty()) return v.blocking;
  auto it = o.blocking.find(std::string_view(v.info.name));
  return it == o.blocking.end() ? v.blocking : it->second;
}

bool set_gemm_blocking(const std::string& variant, GemmBlocking b, std::string* error) {
  const GemmVariant* v = find_variant(variant);
  if (!v) {
    *error = "unknown GEMM variant '" + variant + "'";
    return false;
  }
  if (std::string why = check_blocking(*v, b); !why.empty()) {
    *error = variant + ": " + why;
    return false;
  }
  Overrides& o = overrides();
  std::lock_guard<std::mutex> lock(o.mu);
  o.blocking[variant] = b;
  return true;
}

void reset_gemm_blocking() {
  Overrides& o = overrides();
  std::lock_guard<std::mutex> lock(o.mu);
  o.blocking.clear();
}

bool apply_tuning(const std::string& text, std::string* error) {
  std::map<std::string, GemmBlocking> parsed;
  std::istringstream in(text);
  std::string line;
  for (int number = 1; std::getline(in, line); ++number) {
    line = line.substr(0, line.find('#'));
    std::istringstream words(line);
    std::string name, kc, mc, nc, extra;
    if (!(words >> name)) continue;
    GemmBlocking b{};
    const bool ok = words >> kc >> mc >> nc && !(words >> extra) && parse_field(kc, "kc", &b.kc) &&
                    parse_field(mc, "mc", &b.mc) && parse_field(nc, "nc", &b.nc);
    const std::string where = "line " + std::to_string(number) + ": ";
    if (!ok) {
      *error = where + "expected 'VARIANT kc=K mc=M nc=N'";
      return false;
    }
    const GemmVariant* v = find_variant(name);
    if (!v) {
      *error = where + "unknown GEMM variant '" + name + "'";
      return false;
    }
    if (std::string why = check_blocking(*v, b); !why.empty()) {
      *error = where + name + ": " + why;
      return false;
    }
    parsed[name] = b;
  }
  for (const auto& [name, b] : parsed) set_gemm_blocking(name, b, error);
  return true;
}

std::string tuning_line(const GemmVariant& v, GemmBlocking b) {
  return std::string(v.info.name) + " kc=" + std::to_string(b.kc) + " mc=" + std::to_string(b.mc) +
         " nc=" + std::to_string(b.nc);
}

}  // namespace sure::kernels
