// Running the suremap / surew binaries from the app tests: the command line, its exit code, stdout and
// stderr.
#pragma once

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
  for (const auto& e : std::filesystem::recursive_directory_iterator(dir))
    if (e.path().filename().string().find(".tmp") != std::string::npos) return true;
  return false;
}

inline int count_lines(const std::string& s) {
  int n = 0;
  for (char c : s) n += c == '\n';
  return n;
}

}  // namespace sure::test
