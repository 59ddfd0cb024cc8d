// apps/suremap's role folders include one way, top to bottom: commands -> sources -> online -> outputs ->
// common, with sim/ (the simulated model) under sources/ only; eval/ and bench/ are leaves over common/.
// The corrector itself is reached from online/ only (and benchmarked from bench/).
#include <doctest/doctest.h>

#include <filesystem>
#include <fstream>
#include <map>
#include <regex>
#include <set>
#include <string>

namespace fs = std::filesystem;

TEST_CASE("apps/suremap: includes run one way between the role folders") {
  const std::map<std::string, std::set<std::string>> allowed = {
      {"commands", {"commands", "sources", "sim", "online", "outputs", "common"}},
      {"sources", {"sources", "sim", "online", "outputs", "common"}},
      {"sim", {"sim", "common"}},
      {"online", {"online", "outputs", "common"}},
      {"outputs", {"outputs", "common"}},
      {"common", {"common"}},
      {"eval", {"eval", "common"}},
      {"bench", {"bench", "common"}},
  };
  const std::regex include(R"re(^#include "apps/suremap/([a-z_]+)/)re");
  const fs::path root = fs::path(SURE_SOURCE_DIR) / "apps/suremap";
  int files = 0;
  for (const auto& e : fs::recursive_directory_iterator(root)) {
    if (!e.is_regular_file()) continue;
    const std::string folder = e.path().parent_path().filename().string();
    if (folder == "suremap") continue;  // main.cpp
    INFO(e.path().string());
    REQUIRE(allowed.count(folder) == 1);
    ++files;
    std::ifstream in(e.path());
    for (std::string line; std::getline(in, line);) {
      std::smatch m;
      if (std::regex_search(line, m, include)) CHECK_MESSAGE(allowed.at(folder).count(m[1]) == 1, line);
      if (line == "#include \"surecore/corrector.h\"")
        CHECK_MESSAGE((folder == "online" || folder == "bench"), line);
    }
  }
  CHECK(files > 30);
}
