// Running the suremap / surew binaries from the app tests: the command line, its exit code, stdout and
// stderr.
#pragma once

#include <doctest/doctest.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include "runtime/format/json.h"
#include "tests/json_number.h"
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

// Runs `TOOL ARGS` (a binary of the build) through /bin/sh with stdout / stderr captured into files beside
// `scratch`. `peak_mib`, when given, receives the command's peak resident memory [MiB] (wait4: the shell and
// what it ran, not the earlier children of the test process).
inline AppRun run_tool(const std::string& tool, const std::string& args, const std::filesystem::path& scratch,
                       double* peak_mib = nullptr) {
  const auto o = scratch.string() + ".stdout", e = scratch.string() + ".stderr";
  const std::string cmd = (bin_dir() / tool).string() + " " + args + " > " + o + " 2> " + e;
  AppRun r;
  const pid_t pid = fork();
  if (pid < 0) return r;
  if (pid == 0) {
    execl("/bin/sh", "sh", "-c", cmd.c_str(), static_cast<char*>(nullptr));
    _exit(127);
  }
  int st = 0;
  rusage u{};
  if (wait4(pid, &st, 0, &u) != pid) return r;
  r.exit_code = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
  r.out = slurp(o);
  r.err = slurp(e);
  if (peak_mib) *peak_mib = u.ru_maxrss / 1024.0;
  return r;
}

inline AppRun run_suremap(const std::string& args, const std::filesystem::path& scratch) {
  return run_tool("suremap", args, scratch);
}

// A temporary output file (NAME.tmp.PID) left in `dir` or below it.
inline bool has_temp_file(const std::filesystem::path& dir) {
  std::error_code ec;
  for (const auto& e : std::filesystem::recursive_directory_iterator(dir, ec))
    if (e.path().filename().string().find(".tmp") != std::string::npos) return true;
  return false;
}

// The regular files in `dir` and below it.
inline int count_regular(const std::filesystem::path& dir) {
  int n = 0;
  std::error_code ec;
  for (const auto& e : std::filesystem::recursive_directory_iterator(dir, ec)) n += e.is_regular_file();
  return n;
}

inline int count_lines(const std::string& s) {
  int n = 0;
  for (char c : s) n += c == '\n';
  return n;
}

// Bad input: exit code 2, one line on stderr that names `file` (and holds `word` when given).
inline void expect_bad_input(const AppRun& r, const std::string& file, const std::string& word = "") {
  CAPTURE(r.err);
  CHECK(r.exit_code == 2);
  CHECK(count_lines(r.err) == 1);
  CHECK(r.err.find(file) != std::string::npos);
  if (!word.empty()) CHECK(r.err.find(word) != std::string::npos);
}

}  // namespace sure::test
