// Helpers shared by the suites: where the golden cases live, where tests may write, how a skip is reported.
#pragma once

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>

namespace sure::test {

// ../shared (or $SURE_SHARED_DIR): read-only golden cases and data.
inline std::filesystem::path shared_dir() {
  if (const char* env = std::getenv("SURE_SHARED_DIR"); env && *env) return env;
  return SURE_SHARED_DIR_DEFAULT;
}

// True if shared_dir()/rel exists; otherwise prints one "SKIP" line naming what is missing.
inline bool have_shared(const std::string& rel) {
  const auto p = shared_dir() / rel;
  if (std::filesystem::exists(p)) return true;
  std::printf("SKIP: %s not found (set SURE_SHARED_DIR to the folder holding golden/ and data/)\n",
              p.string().c_str());
  return false;
}

// A writable scratch folder under the build tree, unique per name.
inline std::filesystem::path tmp_dir(const std::string& name) {
  auto p = std::filesystem::path(SURE_TEST_TMP) / name;
  std::filesystem::create_directories(p);
  return p;
}

inline std::filesystem::path bin_dir() {
  return SURE_BIN_DIR;
}

// bin_dir()/name, or "" after printing a SKIP line when it is not built.
inline std::filesystem::path built_tool(const char* name) {
  const std::filesystem::path exe = bin_dir() / name;
  if (std::filesystem::exists(exe)) return exe;
  std::printf("SKIP: %s not built\n", exe.string().c_str());
  return {};
}

}  // namespace sure::test
