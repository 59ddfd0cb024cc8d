// Formats: TUM / KITTI round trips, 16-bit PNG (our stored-deflate encoder, decoded by stb_image), PFM,
// atomic writes and clear errors on bad input.
#include <doctest/doctest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <random>

#include "surecore/io/image_io.h"
#include "surecore/io/trajectory_io.h"
#include "surecore/lie.h"
#include "tests/test_support.h"

using namespace sure::core;
namespace fs = std::filesystem;

TEST_CASE("formats: TUM and KITTI trajectories round-trip exactly") {
  const fs::path dir = sure::test::tmp_dir("formats_traj");
  std::mt19937 rng(4);
  std::normal_distribution<double> nd(0, 1);
  Trajectory t;
  for (int k = 0; k < 20; ++k) {
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.linear() = so3_exp(Eigen::Vector3d(nd(rng), nd(rng), nd(rng)));
    T.translation() = Eigen::Vector3d(nd(rng), nd(rng), nd(rng)) * 10.0;
    t.poses.push_back(T);
    t.stamps.push_back(1305031102.160407 + 0.033 * k);
  }
  for (TrajectoryFormat f : {TrajectoryFormat::kTum, TrajectoryFormat::kKitti}) {
    const std::string path = (dir / (f == TrajectoryFormat::kTum ? "t.tum" : "t.kitti")).string();
    REQUIRE(WriteTrajectory(path, f, t).ok());
    Trajectory r;
    REQUIRE(ReadTrajectory(path, f, &r).ok());
    REQUIRE(r.size() == t.size());
    CHECK(r.has_stamps() == (f == TrajectoryFormat::kTum));
    for (size_t k = 0; k < t.size(); ++k) {
      CHECK((r.poses[k].matrix() - t.poses[k].matrix()).norm() < 1e-14);  // 17 digits; quaternion: 1 ulp-ish
      if (f == TrajectoryFormat::kTum) CHECK(r.stamps[k] == t.stamps[k]);
    }
    CHECK(!fs::exists(path + ".tmp." + std::to_string(::getpid())));
  }
  Trajectory no_stamps = t;
  no_stamps.stamps.clear();
  CHECK(!WriteTumTrajectory((dir / "x.tum").string(), no_stamps).ok());
  TrajectoryFormat f;
  CHECK(ParseTrajectoryFormat("euroc", &f).message().find("euroc") != std::string::npos);
  // Failed writes leave nothing behind.
  CHECK(!WriteKittiTrajectory("/nonexistent-dir/x.txt", t).ok());
}

TEST_CASE("formats: 16-bit PNG from the stored-deflate encoder decodes to the same samples") {
  const fs::path dir = sure::test::tmp_dir("formats_png");
  for (auto [w, h] :
       {std::pair{1, 1}, std::pair{7, 5}, std::pair{300, 120}}) {  // 300×120 spans several blocks
    CAPTURE(w);
    std::vector<uint16_t> px(size_t(w) * h);
    std::mt19937 rng(w);
    for (auto& v : px) v = uint16_t(rng());
    px[0] = 0;
    px.back() = 65535;
    const std::string path = (dir / ("d" + std::to_string(w) + ".png")).string();
    REQUIRE(WritePng16(path, px.data(), w, h).ok());
    Image16 im;
    REQUIRE(ReadPng16(path, &im).ok());
    CHECK(im.w == w);
    CHECK(im.h == h);
    CHECK(im.data == px);
  }
  if (sure::test::have_shared("data/7scenes-700/frame-000000.depth.png")) {
    Image16 d;
    REQUIRE(
        ReadPng16((sure::test::shared_dir() / "data/7scenes-700/frame-000000.depth.png").string(), &d).ok());
    CHECK(d.w == 640);
    CHECK(d.h == 480);
    ImageRgb8 c;
    REQUIRE(ReadImageRgb8((sure::test::shared_dir() / "data/7scenes-700/frame-000000.color.jpg").string(), &c)
                .ok());
    CHECK(c.data.size() == size_t(640) * 480 * 3);
    // A colour JPEG is not a 16-bit depth map.
    const Status st =
        ReadPng16((sure::test::shared_dir() / "data/7scenes-700/frame-000000.color.jpg").string(), &d);
    CHECK(st.message().find("expected a 16-bit single-channel PNG") != std::string::npos);
  }
  Image16 im;
  CHECK(!ReadPng16((dir / "missing.png").string(), &im).ok());
  std::ofstream(dir / "junk.png") << "not a png";
  CHECK(ReadPng16((dir / "junk.png").string(), &im).message().find("junk.png") != std::string::npos);
}

TEST_CASE("formats: PFM round trip (grey and RGB) and bad headers") {
  const fs::path dir = sure::test::tmp_dir("formats_pfm");
  for (int ch : {1, 3}) {
    CAPTURE(ch);
    const int w = 5, h = 3;
    std::vector<float> px(size_t(w) * h * ch);
    for (size_t k = 0; k < px.size(); ++k) px[k] = 0.25f * float(k) - 1.0f;
    px[2] = std::nanf("");  // PFM carries NaN (invalid depth) bit-exactly
    const std::string path = (dir / ("m" + std::to_string(ch) + ".pfm")).string();
    REQUIRE(WritePfm(path, px.data(), w, h, ch).ok());
    ImageF im;
    REQUIRE(ReadPfm(path, &im).ok());
    CHECK(im.w == w);
    CHECK(im.h == h);
    CHECK(im.channels == ch);
    CHECK(std::isnan(im.data[2]));
    im.data[2] = px[2] = 0;
    CHECK(im.data == px);
  }
  ImageF im;
  std::ofstream(dir / "bad.pfm") << "P6\n3 3\n255\n";
  CHECK(ReadPfm((dir / "bad.pfm").string(), &im).message().find("not a PFM") != std::string::npos);
  std::ofstream(dir / "trunc.pfm") << "Pf\n4 4\n-1.0\nabc";
  CHECK(ReadPfm((dir / "trunc.pfm").string(), &im).message().find("truncated") != std::string::npos);
  std::ofstream(dir / "size.pfm") << "Pf\n-4 x\n-1.0\n";
  CHECK(ReadPfm((dir / "size.pfm").string(), &im).message().find("bad PFM header") != std::string::npos);
  const float one = 1.0f;
  CHECK(!WritePfm((dir / "c2.pfm").string(), &one, 1, 1, 2).ok());
}
