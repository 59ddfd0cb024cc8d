#include "apps/command.h"

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <filesystem>
#include <fstream>
#include <new>
#include <span>
#include <sstream>
#include <string_view>

#include "apps/signals.h"
#include "kernels/activation/activation_kernels.h"
#include "kernels/attention/attention_kernels.h"
#include "kernels/cpu.h"
#include "kernels/gemm/gemm_kernels.h"
#include "kernels/math/vmath_arrays.h"
#include "kernels/norm/norm_kernels.h"
#include "kernels/resample/resample_kernels.h"
#include "kernels/rope/rope_kernels.h"
#include "kernels/tuning.h"
#include "runtime/format/crc32.h"
#include "surecore/block_lm.h"
#include "surecore/features_hamming.h"

namespace sure::cli {
namespace {

std::vector<const Command*>& registry() {
  static std::vector<const Command*> commands;
  return commands;
}

// SURE_ISA (kernels/cpu.h) names a level: "" when unset or known, else the one-line error. A known level this
// CPU lacks falls back to the best one, with a warning.
std::string check_isa_env() {
  const char* env = std::getenv("SURE_ISA");
  kernels::Isa isa;
  if (!env || !*env || kernels::parse_isa(env, &isa)) return "";
  return std::string("SURE_ISA=") + env + ": unknown level (expected scalar, avx2, avx512 or neon)";
}

template <class V>
void add_names(std::span<const V> table, std::vector<std::string_view>* names) {
  for (const V& v : table) names->push_back(v.info.name);
}

// Every variant of every registry table this build has (kernels/registry.h): the kernels', surecore's and
// the CRC-32's.
std::vector<std::string_view> variant_names() {
  std::vector<std::string_view> n;
  add_names(kernels::gemm_variants(), &n);
  add_names(kernels::attention_variants(), &n);
  add_names(kernels::layernorm_variants(), &n);
  add_names(kernels::softmax_variants(), &n);
  add_names(kernels::activation_variants(), &n);
  add_names(kernels::rope_rotate_half_2d_variants(), &n);
  add_names(kernels::rope_interleaved_variants(), &n);
  add_names(kernels::bilinear_row_variants(), &n);
  add_names(kernels::vmath_map_variants(), &n);
  add_names(Crc32Variants(), &n);
  add_names(core::HammingMatrixVariants(), &n);
  add_names(core::SubtractABtVariants<1>(), &n);
  add_names(core::SubtractABtVariants<3>(), &n);
  add_names(core::SubtractABtVariants<6>(), &n);
  add_names(core::SubtractABtVariants<7>(), &n);
  return n;
}

// SURE_KERNELS=NAME,... (kernels/registry.h) names variants of this build: "" when unset or every name is
// known, else the one-line error naming the first unknown one.
std::string check_kernels_env() {
  const char* env = std::getenv("SURE_KERNELS");
  if (!env || !*env) return "";
  const std::vector<std::string_view> known = variant_names();
  const std::string_view list = env;
  for (size_t start = 0; start <= list.size();) {
    const size_t comma = std::min(list.find(',', start), list.size());
    const std::string_view name = list.substr(start, comma - start);
    if (!name.empty() && std::find(known.begin(), known.end(), name) == known.end())
      return std::string("SURE_KERNELS=") + env + ": no variant '" + std::string(name) +
             "' in this build (suremap bench kernels lists them)";
    start = comma + 1;
  }
  return "";
}

// SURE_TUNING=FILE (kernels/tuning.h): applied before any command runs; "" when unset or applied, else the
// one-line error.
std::string apply_tuning_env() {
  const char* path = std::getenv("SURE_TUNING");
  if (!path || !*path) return "";
  const std::string where = std::string("SURE_TUNING=") + path + ": ";
  std::error_code ec;
  const auto size = std::filesystem::file_size(path, ec);
  if (ec) return where + "cannot read the file (" + ec.message() + ")";
  if (size > (1 << 20)) return where + "larger than 1 MiB, not a tuning file";
  std::ifstream in(path, std::ios::binary);
  std::ostringstream text;
  if (!(in && text << in.rdbuf()) && size > 0) return where + "cannot read the file";
  std::string error;
  if (!kernels::apply_tuning(text.str(), &error)) return where + error;
  return "";
}

// No registered command matches argv: --version, --help, a command group ("eval --help"), or a usage error.
int no_command(const char* program, int argc, char** argv) {
  const auto is = [&](int i, std::string_view a, std::string_view b) {
    return argc > i && (std::string_view(argv[i]) == a || std::string_view(argv[i]) == b);
  };
  if (is(1, "--version", "-V")) {
    std::printf("%s %s\n", program, SURE_VERSION);
    return 0;
  }
  // A group is the first word of multi-word commands ("eval" of "eval ate"); "" lists every command.
  std::string group;
  for (const Command* c : registry())
    if (argc > 1 && c->name.rfind(std::string(argv[1]) + " ", 0) == 0) group = argv[1];
  const int at = group.empty() ? 1 : 2;  // where --help would be
  const bool help = is(at, "--help", "-h");
  std::FILE* out = help ? stdout : stderr;
  if (!help && argc > at)
    std::fprintf(stderr, "%s: unknown command '%s%s%s'\n", program, group.c_str(), group.empty() ? "" : " ",
                 argv[at]);
  else if (!help)
    std::fprintf(stderr, "%s: %s\n", program, group.empty() ? "no command given" : "no subcommand given");
  std::fprintf(out, "usage: %s %sCOMMAND [options]   (COMMAND --help for its options)\n\ncommands:\n",
               program, group.empty() ? "" : (group + " ").c_str());
  for (const Command* c : registry())
    if (group.empty() || c->name.rfind(group + " ", 0) == 0)
      std::fprintf(out, "  %-18s %s\n", c->name.c_str(), c->summary.c_str());
  return help ? 0 : 2;
}

}  // namespace

Command::Command(std::string_view name_, std::string_view summary_, CommandFn fn_)
    : name(name_), summary(summary_), fn(fn_) {
  registry().push_back(this);
}

int dispatch(const char* program, int argc, char** argv) {
  auto& cmds = registry();
  std::sort(cmds.begin(), cmds.end(), [](const Command* a, const Command* b) { return a->name < b->name; });
  const Command* best = nullptr;
  int best_words = 0;
  for (const Command* c : cmds) {
    // Split c->name into words and match them against argv[1..].
    int words = 0;
    size_t pos = 0;
    bool ok = true;
    while (pos <= c->name.size()) {
      size_t end = c->name.find(' ', pos);
      if (end == std::string::npos) end = c->name.size();
      if (1 + words >= argc || c->name.compare(pos, end - pos, argv[1 + words]) != 0) {
        ok = false;
        break;
      }
      ++words;
      pos = end + 1;
    }
    if (ok && words > best_words) best = c, best_words = words;
  }
  if (!best) return no_command(program, argc, argv);
  std::string err = check_isa_env();
  if (err.empty()) err = check_kernels_env();
  if (err.empty()) err = apply_tuning_env();
  if (!err.empty()) {
    std::fprintf(stderr, "%s: %s\n", program, err.c_str());
    return 2;
  }
  install_signal_handlers();
  // Last line of defence: an exception escaping a command is one line, not an abort. A filesystem error (a
  // symlink loop, a name too long, a folder that cannot be read) names its path and is the input's fault:
  // exit 2. Anything else (out of memory, above all) is exit 1.
  try {
    return best->fn(argc - 1 - best_words, argv + 1 + best_words);
  } catch (const std::filesystem::filesystem_error& e) {
    std::fprintf(stderr, "%s %s: %s\n", program, best->name.c_str(), e.what());
    return 2;
  } catch (const std::bad_alloc&) {
    std::fprintf(stderr, "%s %s: out of memory\n", program, best->name.c_str());
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s %s: %s\n", program, best->name.c_str(), e.what());
  }
  return 1;
}

namespace {

bool IsOption(const std::string& t) {
  return t.rfind("--", 0) == 0;
}

bool Named(const std::string& t, std::string_view name) {
  return IsOption(t) && std::string_view(t).substr(2) == name;
}

}  // namespace

Args::Args(int argc, char** argv) {
  for (int i = 0; i < argc; ++i) tokens_.emplace_back(argv[i]);
  used_.assign(tokens_.size(), false);
  for (size_t i = 0; i < tokens_.size(); ++i)
    if (!IsOption(tokens_[i]) && (i == 0 || !IsOption(tokens_[i - 1]))) positional_.push_back(tokens_[i]);
}

bool Args::has(std::string_view name) const {
  for (const auto& t : tokens_)
    if (t.size() > 2 && Named(t, name)) return true;
  return false;
}

bool Args::flag(std::string_view name) {
  flags_.emplace_back(name);
  for (size_t i = 0; i < tokens_.size(); ++i)
    if (Named(tokens_[i], name)) {
      used_[i] = true;
      // A bare flag followed by a word: that word was not a value, it is a positional.
      if (i + 1 < tokens_.size() && !IsOption(tokens_[i + 1]) && !used_[i + 1])
        positional_.push_back(tokens_[i + 1]);
      return true;
    }
  return false;
}

std::string Args::get(std::string_view name, std::string_view fallback) {
  values_.emplace_back(name);
  for (size_t i = 0; i + 1 < tokens_.size(); ++i)
    if (Named(tokens_[i], name)) {
      used_[i] = used_[i + 1] = true;
      return tokens_[i + 1];
    }
  return std::string(fallback);
}

std::vector<std::string> Args::positional() {
  takes_positional_ = true;
  return positional_;
}

std::string Args::leftover() const {
  const auto asked = [](const std::vector<std::string>& names, std::string_view n) {
    return std::find(names.begin(), names.end(), n) != names.end();
  };
  for (size_t i = 0; i < tokens_.size(); ++i) {
    if (used_[i]) continue;
    const std::string& t = tokens_[i];
    if (!IsOption(t)) {  // a positional: after an option only if that was a bare flag
      if (takes_positional_) continue;
      return "unexpected argument '" + t + "' (options start with --; --help lists them)";
    }
    const std::string n = t.substr(2);
    const bool repeated =
        std::count_if(tokens_.begin(), tokens_.end(), [&](const std::string& u) { return Named(u, n); }) > 1;
    if (repeated && (asked(values_, n) || asked(flags_, n)))
      return "option '" + t + "' is given more than once";
    if (asked(values_, n)) return "option '" + t + "' needs a value";
    return "unknown option '" + t + "'";
  }
  return "";
}

}  // namespace sure::cli
