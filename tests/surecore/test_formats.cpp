// Formats: TUM / KITTI round trips, 16-bit PNG (our stored-deflate encoder, decoded by stb_image), PFM,
// atomic writes and clear errors on bad input.
#include <doctest/doctest.h>
#include <unistd.h>

#include <cstring>
#include <filesystem>
#include <fstream>
#include <random>

#include "runtime/image/image.h"
#include "surecore/io/image_io.h"
#include "surecore/io/ply_io.h"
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
    sure::ImageU8 c;
    REQUIRE(
        sure::load_image((sure::test::shared_dir() / "data/7scenes-700/frame-000000.color.jpg").string(), &c)
            .ok());
    CHECK(c.rgb.size() == size_t(640) * 480 * 3);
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

TEST_CASE("formats: PLY round trips (binary and ASCII, with and without colour) and bad files") {
  const fs::path dir = sure::test::tmp_dir("formats_ply");
  PointCloud pc;
  for (int k = 0; k < 100; ++k) {
    pc.points.emplace_back(0.5f * k, -0.25f * k, 1.0f + 0.125f * k);  // exactly representable in float
    pc.colors.push_back({uint8_t(k), uint8_t(255 - k), uint8_t(2 * k)});
  }
  for (bool binary : {true, false})
    for (bool color : {true, false}) {
      CAPTURE(binary);
      CAPTURE(color);
      PointCloud in = pc;
      if (!color) in.colors.clear();
      const std::string path =
          (dir / (std::string(binary ? "b" : "a") + (color ? "c" : "") + ".ply")).string();
      REQUIRE(WritePly(path, in, binary).ok());
      PointCloud r;
      REQUIRE(ReadPly(path, &r).ok());
      CHECK(r.points == in.points);
      CHECK(r.colors == in.colors);
    }
  // A big-endian double file with an extra property and a face element after the vertices.
  std::string be =
      "ply\nformat binary_big_endian 1.0\nelement vertex 2\nproperty double x\nproperty double y\n"
      "property double z\nproperty float quality\nelement face 0\nproperty list uchar int vertex_index\n"
      "end_header\n";
  auto put_d = [&](double v) {
    uint64_t b;
    std::memcpy(&b, &v, 8);
    for (int k = 7; k >= 0; --k) be.push_back(char((b >> (8 * k)) & 0xFF));
  };
  auto put_f = [&](float v) {
    uint32_t b;
    std::memcpy(&b, &v, 4);
    for (int k = 3; k >= 0; --k) be.push_back(char((b >> (8 * k)) & 0xFF));
  };
  put_d(1.5), put_d(-2.0), put_d(3.25), put_f(0.5f), put_d(4.0), put_d(8.0), put_d(-1.0), put_f(0.25f);
  std::ofstream(dir / "be.ply", std::ios::binary) << be;
  PointCloud r;
  REQUIRE(ReadPly((dir / "be.ply").string(), &r).ok());
  REQUIRE(r.points.size() == 2);
  CHECK(r.points[1] == Eigen::Vector3d(4.0, 8.0, -1.0));
  CHECK(r.colors.empty());
  std::ofstream(dir / "trunc.ply")
      << "ply\nformat binary_little_endian 1.0\nelement vertex 5\nproperty float x\n"
         "property float y\nproperty float z\nend_header\nabc";
  CHECK(ReadPly((dir / "trunc.ply").string(), &r).message().find("truncated") != std::string::npos);
  std::ofstream(dir / "nan.ply")
      << "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\n"
         "property float z\nend_header\n1 nan 2\n";
  CHECK(!ReadPly((dir / "nan.ply").string(), &r).ok());
  std::ofstream(dir / "noz.ply")
      << "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\n"
         "end_header\n1 2\n";
  CHECK(ReadPly((dir / "noz.ply").string(), &r).message().find("lack x, y or z") != std::string::npos);
  CHECK(ReadPly((dir / "missing.ply").string(), &r).message().find("missing.ply") != std::string::npos);
}
