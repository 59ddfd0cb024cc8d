// suremap eval recon against an independent implementation of the official benchmark's definitions
// (tests/apps/recon_reference.py: numpy, brute-force nearest neighbours) on the same clouds: a box room with
// a densely sampled patch (exercises the voxel averaging), noise and outliers; once as
// per-pixel correspondences under an unknown Sim(3) (--umeyama), once with a small rigid offset (ICP).
// Skips when Debian's python3 with numpy is absent.
#include <doctest/doctest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <cstdio>
#include <random>

#include "surecore/io/ply_io.h"
#include "tests/apps/app_runner.h"

using namespace sure::test;
using sure::json_parse;
using sure::JsonValue;

namespace {

std::vector<Eigen::Vector3d> room_points(std::mt19937& rng) {
  std::uniform_real_distribution<double> u(-0.004, 0.004);
  std::vector<Eigen::Vector3d> pts;
  const double X = 1.5, Y = 1.0, Z = 1.2, step = 0.03;
  for (double a = 0; a <= X; a += step)
    for (double b = 0; b <= Z; b += step) {
      pts.emplace_back(a + u(rng), 0, b + u(rng));  // floor
      pts.emplace_back(a + u(rng), Y, b + u(rng));  // ceiling
    }
  for (double a = 0; a <= X; a += step)
    for (double b = 0; b <= Y; b += step) pts.emplace_back(a + u(rng), b + u(rng), Z);  // back wall
  for (double a = 0; a <= Z; a += step)
    for (double b = 0; b <= Y; b += step) {
      pts.emplace_back(0, b + u(rng), a + u(rng));  // left wall
      pts.emplace_back(X, b + u(rng), a + u(rng));  // right wall
    }
  for (double a = 0.5; a <= 0.8; a += 0.004)  // a dense patch on the floor: several points per voxel
    for (double b = 0.3; b <= 0.6; b += 0.004) pts.emplace_back(a, 0.001 * u(rng), b);
  return pts;
}

bool python_numpy() {
  return std::system("/usr/bin/python3 -c 'import numpy' > /dev/null 2>&1") == 0;
}

void write(const std::filesystem::path& p, const std::vector<Eigen::Vector3d>& pts) {
  sure::core::PointCloud c;
  c.points = pts;
  REQUIRE(sure::core::WritePly(p.string(), c).ok());
}

}  // namespace

TEST_CASE("eval recon: matches an independent numpy implementation of the benchmark's definitions") {
  if (!python_numpy()) {
    std::printf("SKIP: /usr/bin/python3 with numpy not found (apt-get install python3-numpy)\n");
    return;
  }
  const auto dir = tmp_dir("eval_recon_reference");
  const auto script = std::filesystem::path(__FILE__).parent_path() / "recon_reference.py";
  REQUIRE(std::filesystem::exists(script));
  std::mt19937 rng(4);
  const std::vector<Eigen::Vector3d> gt = room_points(rng);
  std::normal_distribution<double> noise(0.0, 0.01);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  // The prediction: each GT point (one to one, as per-pixel correspondences) with 1 cm noise, 4 % of them
  // outliers up to 15 cm off.
  std::vector<Eigen::Vector3d> pred(gt.size());
  for (size_t k = 0; k < gt.size(); ++k) {
    Eigen::Vector3d p = gt[k] + Eigen::Vector3d(noise(rng), noise(rng), noise(rng));
    if (unit(rng) < 0.04) p += 0.3 * Eigen::Vector3d(unit(rng) - 0.5, unit(rng) - 0.5, unit(rng) - 0.5);
    pred[k] = p;
  }
  for (int mode = 0; mode < 2; ++mode) {
    CAPTURE(mode);
    Eigen::Matrix3d R;
    Eigen::Vector3d t;
    double s;
    if (mode == 0) {  // unknown similarity: --umeyama recovers it from the correspondences
      R = Eigen::AngleAxisd(0.4, Eigen::Vector3d(0.2, 1, 0.3).normalized()).toRotationMatrix();
      t = Eigen::Vector3d(0.5, -1.0, 2.0);
      s = 1.7;
    } else {  // a small rigid offset for the ICP
      R = Eigen::AngleAxisd(0.03, Eigen::Vector3d(0.1, 1, 0.2).normalized()).toRotationMatrix();
      t = Eigen::Vector3d(0.02, -0.015, 0.01);
      s = 1.0;
    }
    std::vector<Eigen::Vector3d> p(pred.size());
    for (size_t k = 0; k < pred.size(); ++k) p[k] = s * (R * pred[k]) + t;
    const auto pred_ply = dir / ("pred" + std::to_string(mode) + ".ply"), gt_ply = dir / "gt.ply";
    write(pred_ply, p);
    write(gt_ply, gt);
    const std::string args = pred_ply.string() + " " + gt_ply.string() + (mode == 0 ? " --umeyama" : "");
    const AppRun ours = run_suremap("eval recon --json --pred " + pred_ply.string() + " --gt " +
                                        gt_ply.string() + (mode == 0 ? " --umeyama" : ""),
                                    dir / ("ours" + std::to_string(mode)));
    REQUIRE(ours.exit_code == 0);
    const std::string ref_out = (dir / ("ref" + std::to_string(mode) + ".json")).string();
    REQUIRE(std::system(("/usr/bin/python3 " + script.string() + " " + args + " > " + ref_out).c_str()) == 0);
    JsonValue a, b;
    REQUIRE(json_parse(ours.out, &a).ok());
    REQUIRE(json_parse(slurp(ref_out), &b).ok());
    for (const char* key :
         {"acc", "comp", "chamfer", "precision", "recall", "f1", "pred_points", "gt_points"})
      std::printf("eval recon cross-check mode %d %-10s ours %.9g reference %.9g delta %.3g\n", mode, key,
                  json_number(a, key), json_number(b, key), json_number(a, key) - json_number(b, key));
    CHECK(json_number(a, "pred_points") == json_number(b, "pred_points"));
    CHECK(json_number(a, "gt_points") == json_number(b, "gt_points"));
    for (const char* key : {"acc", "comp", "chamfer"}) {
      CAPTURE(key);
      CHECK(std::abs(json_number(a, key) - json_number(b, key)) < 1e-6);  // metres
    }
    for (const char* key : {"precision", "recall", "f1"}) {
      CAPTURE(key);
      CHECK(std::abs(json_number(a, key) - json_number(b, key)) < 0.02);  // percent
    }
    CHECK(json_number(a, "f1") > 50.0);
  }
}
