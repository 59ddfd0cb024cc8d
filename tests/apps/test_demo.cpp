// suremap demo end to end: the built-in scene must show the correction working (ATE cut by >= 50 %) and write
// valid outputs of every kind.
#include <doctest/doctest.h>
#include <stb_image.h>

#include <cmath>
#include <cstring>
#include <filesystem>

#include "tests/apps/app_runner.h"

namespace fs = std::filesystem;
using namespace sure::test;

TEST_CASE("demo: ATE cut by at least 50 % and every output valid") {
  const fs::path out = tmp_dir("apps_demo") / "out";
  fs::remove_all(out);
  const AppRun r = run_suremap("demo --json --quiet --save-depth --save-uncertainty --out " + out.string(),
                               tmp_dir("apps_demo") / "run");
  INFO("stderr: " << r.err);
  REQUIRE(r.exit_code == 0);
  sure::JsonValue v;
  REQUIRE(sure::json_parse(r.out, &v).ok());
  const double raw = json_number(v, "ate_raw_sim3"), full = json_number(v, "ate_sim3");
  CAPTURE(raw);
  CAPTURE(full);
  CHECK(raw > 0.01);         // the simulated errors are visible at all
  CHECK(full <= 0.5 * raw);  // acceptance: the full pipeline halves the ATE
  CHECK(json_number(v, "scale_anchors") >= 3);
  CHECK(json_number(v, "gn_edges_accepted") > 0);
  const sure::JsonValue* stages = v.find("ate_stages_sim3");
  REQUIRE(stages);
  CHECK(json_number(*stages, "scale_only") < raw);

  const int frames = static_cast<int>(json_number(v, "frames"));
  CHECK(count_lines(slurp(out / "trajectory.tum")) == frames);
  CHECK(count_lines(slurp(out / "trajectory_raw.tum")) == frames);
  CHECK(count_lines(slurp(out / "trajectory.kitti")) == frames);
  sure::JsonValue report;
  CHECK(sure::json_parse(slurp(out / "report.json"), &report).ok());

  // PLY: binary little-endian, vertex count matches the payload (15 bytes per vertex).
  const std::string ply = slurp(out / "points.ply");
  const size_t end = ply.find("end_header\n");
  REQUIRE(end != std::string::npos);
  CHECK(ply.rfind("ply\nformat binary_little_endian 1.0\n", 0) == 0);
  const size_t at = ply.find("element vertex ");
  const long vertices = std::atol(ply.c_str() + at + 15);
  CHECK(vertices > 1000);
  CHECK(ply.size() - (end + 11) == static_cast<size_t>(vertices) * 15);
  float xyz[3];
  std::memcpy(xyz, ply.data() + end + 11, 12);
  CHECK(std::isfinite(xyz[0]));

  // depth/: 16-bit PNG, mm; the room is 8 x 6 m seen at 0.8 x metric scale.
  const std::string png = slurp(out / "depth" / "000000.png");
  const auto* data = reinterpret_cast<const stbi_uc*>(png.data());
  CHECK(stbi_is_16_bit_from_memory(data, static_cast<int>(png.size())));
  int w = 0, h = 0, c = 0;
  stbi_us* px = stbi_load_16_from_memory(data, static_cast<int>(png.size()), &w, &h, &c, 1);
  REQUIRE(px);
  CHECK(w == static_cast<int>(json_number(v, "width")));
  CHECK(h == static_cast<int>(json_number(v, "height")));
  int plausible = 0;
  for (int i = 0; i < w * h; ++i) plausible += px[i] > 200 && px[i] < 10000;
  stbi_image_free(px);
  CHECK(plausible == w * h);
  // uncertainty/: 8-bit colour PNG of the same size.
  const std::string upng = slurp(out / "uncertainty" / "000001.png");
  int uw = 0, uh = 0, uc = 0;
  CHECK(stbi_info_from_memory(reinterpret_cast<const stbi_uc*>(upng.data()), static_cast<int>(upng.size()),
                              &uw, &uh, &uc));
  CHECK(uw == w);
  CHECK(uc == 3);
  // No temporary files left behind.
  CHECK_FALSE(has_temp_file(out));
}

TEST_CASE("demo: --help and bad options") {
  const fs::path s = tmp_dir("apps_demo") / "help";
  const AppRun h = run_suremap("demo --help", s);
  CHECK(h.exit_code == 0);
  CHECK(h.out.find("usage: suremap demo") != std::string::npos);
  const AppRun b = run_suremap("demo --frames abc --out " + (tmp_dir("apps_demo") / "bad").string(), s);
  CHECK(b.exit_code == 2);
  CHECK(count_lines(b.err) == 1);
}
