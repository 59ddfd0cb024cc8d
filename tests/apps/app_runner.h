// Running the suremap binary from the app tests: the command line, its exit code, stdout and stderr.
#pragma once

#include <sys/wait.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include "runtime/format/json.h"
#include "tests/test_support.h"

namespace sure::test {

struct AppRun {
  int exit_code = -1;
  std::string out, err;
};

inline std::string slurp(const std::filesystem::path& p) {
  std::ifstream f(p, std::ios::binary);
  std::ostringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

// Runs `suremap ARGS` with stdout / stderr captured into files beside `scratch`.
inline AppRun run_suremap(const std::string& args, const std::filesystem::path& scratch) {
  const auto o = scratch.string() + ".stdout", e = scratch.string() + ".stderr";
  const std::string cmd = (bin_dir() / "suremap").string() + " " + args + " > " + o + " 2> " + e;
  const int st = std::system(cmd.c_str());
  AppRun r;
  r.exit_code = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
  r.out = slurp(o);
  r.err = slurp(e);
  return r;
}

inline int count_lines(const std::string& s) {
  int n = 0;
  for (char c : s) n += c == '\n';
  return n;
}

// Number member of a JSON object (NaN when absent or not a number).
inline double json_number(const JsonValue& v, const char* key) {
  const JsonValue* x = v.find(key);
  return x && x->is_number() ? x->as_double() : std::nan("");
}

}  // namespace sure::test
