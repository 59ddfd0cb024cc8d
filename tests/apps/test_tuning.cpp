// SURE_TUNING=FILE (kernels/tuning.h): a malformed or missing tuning file stops every command with one line
// naming the file (and the line), exit code 2; a valid one is applied and the command runs.
#include <doctest/doctest.h>

#include <cmath>
#include <filesystem>
#include <fstream>

#include "kernels/gemm/gemm_kernels.h"
#include "kernels/tuning.h"
#include "tests/apps/app_runner.h"

namespace fs = std::filesystem;
using namespace sure::test;

namespace {

fs::path write_file(const std::string& name, const std::string& text) {
  const fs::path p = tmp_dir("tuning") / name;
  std::ofstream(p, std::ios::binary) << text;
  return p;
}

// `SURE_TUNING=tuning suremap eval ate --help`: its exit code and stderr.
AppRun run_with_tuning(const fs::path& tuning) {
  const fs::path scratch = tmp_dir("tuning") / "run";
  const std::string cmd = "SURE_TUNING=" + tuning.string() + " " + (bin_dir() / "suremap").string() +
                          " eval ate --help > /dev/null 2> " + scratch.string() + ".err";
  const int st = std::system(cmd.c_str());
  AppRun r;
  r.exit_code = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
  r.err = slurp(scratch.string() + ".err");
  return r;
}

}  // namespace

TEST_CASE("SURE_TUNING: a malformed or missing file is one line naming it and exit 2; a valid one runs") {
  const sure::kernels::GemmVariant& v =
      sure::kernels::gemm_variants().back();  // the scalar one: always built
  const std::string name = v.info.name;
  const fs::path bad =
      write_file("bad.tuning", "# comment\n" + name + " kc=256 mc=" + std::to_string(v.mr + 1) +
                                   " nc=" + std::to_string(v.panel) + "\n");
  AppRun r = run_with_tuning(bad);
  CHECK(r.exit_code == 2);
  CHECK(count_lines(r.err) == 1);
  CHECK(r.err.find(bad.string()) != std::string::npos);
  CHECK(r.err.find("line 2") != std::string::npos);

  const fs::path missing = tmp_dir("tuning") / "no-such.tuning";
  r = run_with_tuning(missing);
  CHECK(r.exit_code == 2);
  CHECK(count_lines(r.err) == 1);
  CHECK(r.err.find(missing.string()) != std::string::npos);

  r = run_with_tuning(write_file("good.tuning", sure::kernels::tuning_line(v, v.blocking) + "\n"));
  CHECK(r.exit_code == 0);
  CHECK(r.err.empty());
}

TEST_CASE("bench kernels: --sweep-out without --sweep is a usage error") {
  const AppRun r = run_suremap("bench kernels --sweep-out x.tuning", tmp_dir("tuning") / "sweep_usage");
  CHECK(r.exit_code == 2);
  CHECK(count_lines(r.err) == 1);
}
