// suremap eval pgo: the SE(3) mode on a benchmark graph, --json keys, --out, and exit 2 with one line naming
// the file and line for bad input.
#include <doctest/doctest.h>

#include <cmath>
#include <fstream>

#include "tests/apps/app_runner.h"

using namespace sure::test;
using sure::json_parse;
using sure::JsonValue;

TEST_CASE("eval pgo: tinyGrid3D to its optimum, --json, --out, bad input") {
  const auto dir = tmp_dir("eval_pgo");
  if (have_shared("data/pgo/tinyGrid3D.g2o")) {
    const std::string g2o = (shared_dir() / "data/pgo/tinyGrid3D.g2o").string();
    const auto out = dir / "opt.g2o";
    std::filesystem::remove(out);
    const AppRun r = run_suremap("eval pgo --g2o " + g2o + " --json --out " + out.string(), dir / "tiny");
    REQUIRE(r.exit_code == 0);
    JsonValue v;
    REQUIRE(json_parse(r.out, &v).ok());
    CHECK(v.find("objective")->as_string() == "chordal");
    CHECK(json_number(v, "final_objective") == doctest::Approx(18.519366).epsilon(1e-6));
    CHECK(json_number(v, "initial_objective") >= json_number(v, "final_objective"));
    CHECK(json_number(v, "iterations") >= 1);
    CHECK(json_number(v, "seconds") >= 0);
    // The written graph is optimal already: optimising it again from its vertices changes nothing.
    const AppRun again = run_suremap("eval pgo --g2o " + out.string() + " --init file --json", dir / "again");
    REQUIRE(again.exit_code == 0);
    JsonValue w;
    REQUIRE(json_parse(again.out, &w).ok());
    CHECK(json_number(w, "file_objective") == doctest::Approx(18.519366).epsilon(1e-6));
    // g2o objective on the same file: runs, lowers chi2.
    const AppRun g =
        run_suremap("eval pgo --g2o " + g2o + " --objective g2o --init file --json", dir / "g2o");
    REQUIRE(g.exit_code == 0);
    JsonValue x;
    REQUIRE(json_parse(g.out, &x).ok());
    CHECK(json_number(x, "final_objective") < json_number(x, "initial_objective"));
  }
  // Bad input: exit 2, one line naming file and line.
  const auto bad = dir / "bad.g2o";
  {
    std::ofstream f(bad);
    f << "VERTEX_SE3:QUAT 0 0 0 0 0 0 0 1\nVERTEX_SE3:QUAT 1 0 0 zero 0 0 0 1\n";
  }
  AppRun r = run_suremap("eval pgo --g2o " + bad.string(), dir / "bad");
  CHECK(r.exit_code == 2);
  CHECK(r.err.find(bad.string() + ":2:") != std::string::npos);
  CHECK(count_lines(r.err) == 1);
  // Information matrices that are not positive definite (--objective g2o): one warning per edge naming the
  // file, line and vertex ids, at most 10 lines then a count; each projected to the nearest PSD matrix, so
  // the run goes on. 12 such edges along a chain (vertex ids 100..112); I11 = 1, I16 = 2: eigenvalues 1 ± 2.
  {
    std::ofstream f(bad);
    for (int k = 0; k <= 12; ++k) f << "VERTEX_SE3:QUAT " << 100 + k << " " << k << " 0 0 0 0 0 1\n";
    for (int k = 0; k < 12; ++k)
      f << "EDGE_SE3:QUAT " << 100 + k << " " << 101 + k
        << " 1 0.1 0 0 0 0 1 1 0 0 0 0 2 1 0 0 0 0 1 0 0 0 1 0 0 1 0 1\n";
  }
  r = run_suremap("eval pgo --g2o " + bad.string() + " --objective g2o --init file --json", dir / "npd");
  CHECK(r.exit_code == 0);
  CHECK(count_lines(r.err) == 11);
  CHECK(r.err.find(bad.string() + ":14: edge 100 -> 101: the information matrix is not positive definite "
                                  "(smallest eigenvalue -1)") != std::string::npos);
  CHECK(r.err.find(bad.string() + ":23: edge 109 -> 110") != std::string::npos);
  CHECK(r.err.find("edge 110 -> 111") == std::string::npos);
  CHECK(r.err.find(bad.string() + ": 2 more edges") != std::string::npos);
  {
    JsonValue v;
    REQUIRE(json_parse(r.out, &v).ok());
    CHECK(json_number(v, "projected_information") == 12);
    CHECK(std::isfinite(json_number(v, "final_objective")));
    CHECK(json_number(v, "final_objective") >= 0);  // PSD: χ² bounded below
    CHECK(json_number(v, "final_objective") < json_number(v, "initial_objective"));
  }
  // The chordal objective reads only the diagonal blocks (positive definite here): no warning.
  r = run_suremap("eval pgo --g2o " + bad.string() + " --json", dir / "npd_chordal");
  CHECK(r.exit_code == 0);
  CHECK(r.err.empty());
  r = run_suremap("eval pgo --g2o " + (dir / "missing.g2o").string(), dir / "missing");
  CHECK(r.exit_code == 2);
  r = run_suremap("eval pgo --g2o x --objective nope", dir / "usage");
  CHECK(r.exit_code == 2);
}
