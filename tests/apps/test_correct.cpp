// suremap correct end to end on predictions built from real 7-Scenes data (ground-truth depth and poses with
// simulated model errors: segment-wise translation scale drift, translation noise, a few bad frames, depth
// noise; keyframe windows from the ground truth at another scale), and its refusal of bad input.
#include <doctest/doctest.h>
#include <stb_image_write.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>

#include "runtime/image/image.h"
#include "surecore/lie.h"
#include "tests/apps/app_runner.h"
#include "tests/apps/predictions_writer.h"
#include "tests/jpeg_fixture.h"
#include "tests/seven_scenes.h"

namespace fs = std::filesystem;
using namespace sure::test;

namespace {

constexpr int kStep = 2;      // every 2nd 7-Scenes frame
constexpr int kFrames = 350;  // 700 source frames
constexpr int kSub = 4;       // every 4th pixel: 160 x 120

Eigen::Isometry3d read_pose(const fs::path& p) {
  Eigen::Isometry3d T;
  if (!seven_scenes::ReadPose(p.string(), &T)) FAIL(p.string() << ": missing or not 16 numbers");
  return T;
}

// Ground-truth depth [m] subsampled by kSub (0 invalid).
std::vector<float> read_depth(const fs::path& p, int* w, int* h) {
  std::vector<uint16_t> mm;
  REQUIRE(seven_scenes::ReadDepthMm(p.string(), kSub, &mm, w, h));
  std::vector<float> d(mm.size());
  for (size_t i = 0; i < d.size(); ++i)
    d[i] = mm[i] == 0 || mm[i] == 65535 || mm[i] > 10000 ? 0.0f : mm[i] / 1000.0f;
  return d;
}

struct Built {
  fs::path dir, gt;
};

// The predictions folder (once per test run).
Built build_7scenes_predictions() {
  const fs::path src = shared_dir() / "data" / "7scenes-700";
  const fs::path root = tmp_dir("apps_correct");
  Built b{root / "pred", root / "gt.tum"};
  if (fs::exists(b.dir / "done_v3")) return b;
  fs::remove_all(b.dir);
  std::mt19937 rng(1234);
  std::normal_distribution<double> N(0, 1);
  std::uniform_real_distribution<double> U(-1, 1);
  const double g = 0.9, gw = 0.9 * 1.2;  // stream and window global scales

  // Segment-wise drift of the translation scale (log levels in ±0.3, segments 60-100 frames, 20-frame ramps).
  std::vector<double> drift(kFrames);
  {
    int start = 0;
    double prev = 0.3 * U(rng);
    while (start < kFrames) {
      const int len = 60 + static_cast<int>(40 * (0.5 + 0.5 * U(rng)));
      const double cur = 0.3 * U(rng);
      for (int i = start; i < std::min(kFrames, start + len); ++i)
        drift[i] = std::exp(prev + (cur - prev) * std::min(1.0, (i - start) / 20.0));
      prev = cur;
      start += len;
    }
  }
  const std::vector<int> bad = {60, 170, 260};

  std::vector<Eigen::Isometry3d> gt(kFrames), raw(kFrames);
  std::vector<std::vector<float>> gt_depth(kFrames);
  int w = 0, h = 0;
  for (int k = 0; k < kFrames; ++k) {
    gt[k] = read_pose(src / ("frame-" + frame_name(k * kStep, ".pose.txt")));
    gt_depth[k] = read_depth(src / ("frame-" + frame_name(k * kStep, ".depth.png")), &w, &h);
    if (k == 0) {
      raw[0] = gt[0];
      raw[0].translation() *= g;
      continue;
    }
    const Eigen::Isometry3d rel = gt[k - 1].inverse() * gt[k];
    Eigen::Isometry3d e = rel;
    const double len = rel.translation().norm();
    e.translation() =
        g * drift[k] * rel.translation() + g * (0.08 * len + 5e-4) * Eigen::Vector3d(N(rng), N(rng), N(rng));
    e.linear() =
        rel.linear() * sure::core::so3_exp(0.05 * M_PI / 180 * Eigen::Vector3d(N(rng), N(rng), N(rng)));
    if (std::find(bad.begin(), bad.end(), k) != bad.end())  // a bad frame: a 3 cm jump
      e.translation() += g * 0.03 * Eigen::Vector3d(U(rng), U(rng), U(rng)).normalized();
    raw[k] = raw[k - 1] * e;
  }
  const double fx = 585.0 / kSub, cx = 320.0 / kSub, cy = 240.0 / kSub;
  write_text(b.dir / "meta.json", meta_json(w, h, fx, fx, cx, cy));
  std::vector<int> idx(kFrames);
  for (int k = 0; k < kFrames; ++k) idx[k] = k;
  write_text(b.dir / "poses.tum", tum_text(idx, raw));
  write_text(b.gt, tum_text(idx, gt));
  for (int k = 0; k < kFrames; ++k) {
    const bool is_bad = std::find(bad.begin(), bad.end(), k) != bad.end();
    std::vector<float> d(gt_depth[k].size()), su(d.size()), sv(d.size());
    const double ph = M_PI * U(rng);
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x) {
        const size_t p = static_cast<size_t>(y) * w + x;
        const float z = gt_depth[k][p];
        const double bias = 0.02 * std::sin(2 * M_PI * x / w + ph) * std::cos(2 * M_PI * y / h);
        // Per-pixel white noise 0.2 % (as tests/surecore/sevenscenes_sim.h: a network's depth errors are
        // mostly the smooth 2 % bias field above, not pixel noise); bad frames 10 %.
        const double noise = is_bad ? 0.10 : 0.002;
        d[p] = z > 0 ? static_cast<float>(g * z * (is_bad ? 1.3 : 1.0) * (1 + bias) * (1 + noise * N(rng)))
                     : 0.0f;
        double edge = 0;
        if (x > 0 && y > 0 && x + 1 < w && y + 1 < h && z > 0)
          for (size_t q : {p - 1, p + 1, p - w, p + w})
            edge = std::max(edge, gt_depth[k][q] > 0 ? std::abs(gt_depth[k][q] - z) / z : 1.0);
        su[p] = static_cast<float>((edge > 0.05 ? 1.5 : 0.0) + (is_bad ? 2.0 : 0.0) + 0.3 * N(rng));
        sv[p] = su[p] + static_cast<float>(0.1 * N(rng));
      }
    write_pfm(b.dir / "depth" / frame_name(k, ".pfm"), w, h, d);
    write_pfm(b.dir / "sigma" / frame_name(k, "_u.pfm"), w, h, su);
    write_pfm(b.dir / "sigma" / frame_name(k, "_v.pfm"), w, h, sv);
  }
  // Keyframe windows as the runner schedules them: the last 20 fixed keyframes (every 5th frame), first when
  // 20 exist, then every 10 keyframes; poses relative to the window's first frame at scale gw.
  for (int last = 95; last < kFrames; last += 50) {
    const fs::path wd = b.dir / "windows" / ("w" + frame_name(last, ""));
    std::vector<int> ids;
    std::vector<Eigen::Isometry3d> poses;
    for (int k = last - 95; k <= last; k += 5) {
      Eigen::Isometry3d P = gt[last - 95].inverse() * gt[k];
      P.translation() = gw * (P.translation() + 0.003 * Eigen::Vector3d(N(rng), N(rng), N(rng)));
      ids.push_back(k);
      poses.push_back(P);
      std::vector<float> d(gt_depth[k].size());
      for (size_t p = 0; p < d.size(); ++p)
        d[p] = gt_depth[k][p] > 0 ? static_cast<float>(gw * gt_depth[k][p] * (1 + 0.01 * N(rng))) : 0.0f;
      write_pfm(wd / "depth" / frame_name(k, ".pfm"), w, h, d);
    }
    write_text(wd / "poses.tum", tum_text(ids, poses));
  }
  // Colour images (every 4th pixel, as the depth): the map's colours and the model-free loop descriptors.
  fs::create_directories(b.dir / "images");
  for (int k = 0; k < kFrames; ++k) {
    sure::ImageU8 sub;
    REQUIRE(seven_scenes::ReadColor((src / ("frame-" + frame_name(k * kStep, ".color.jpg"))).string(), kSub,
                                    &sub));
    REQUIRE(stbi_write_png((b.dir / "images" / frame_name(k, ".png")).string().c_str(), w, h, 3,
                           sub.rgb.data(), w * 3));
  }
  write_text(b.dir / "done_v3", "");
  return b;
}

// A small synthetic predictions folder (a camera sliding in front of a wall), for the bad-input cases.
fs::path small_predictions(const std::string& name) {
  const fs::path dir = tmp_dir("apps_correct_bad") / name;
  write_wall_predictions(dir);
  return dir;
}

}  // namespace

TEST_CASE("correct: 7-Scenes predictions with simulated errors, ATE cut by each stage") {
  if (!have_shared("data/7scenes-700")) return;
  const Built b = build_7scenes_predictions();
  const fs::path out = tmp_dir("apps_correct") / "out";
  fs::remove_all(out);
  const AppRun r = run_suremap("correct --json --quiet --overwrite --predictions " + b.dir.string() +
                                   " --gt " + b.gt.string() + " --out " + out.string(),
                               tmp_dir("apps_correct") / "run");
  INFO("stderr: " << r.err);
  REQUIRE(r.exit_code == 0);
  sure::JsonValue v;
  REQUIRE(sure::json_parse(r.out, &v).ok());
  const double raw = json_number(v, "ate_raw_sim3"), gn = json_number(v, "ate_gn_sim3"),
               full = json_number(v, "ate_sim3"), scale = json_number(v, "ate_scale_sim3");
  MESSAGE("7-Scenes ATE raw " << raw << "  +GN " << gn << "  scale only " << scale << "  full " << full);
  CHECK(json_number(v, "frames") == kFrames);
  CHECK(raw > 0.02);
  CHECK(gn < raw);   // stage 1: uncertainty-weighted GN
  CHECK(full < gn);  // stage 2: + window scale recalibration
  CHECK(scale < raw);
  CHECK(json_number(v, "scale_anchors") >= 3);
  CHECK(json_number(v, "gn_edges_accepted") > kFrames / 2);
  CHECK(json_number(v, "loops") == 0);
  CHECK(count_lines(slurp(out / "trajectory.tum")) == kFrames);
  CHECK(count_lines(slurp(out / "trajectory_raw.tum")) == kFrames);
  CHECK(count_lines(slurp(out / "trajectory.kitti")) == kFrames);
  CHECK(fs::file_size(out / "points.ply") > 1000);
  // Raw trajectory = the input poses, stamps = the input's frame indices.
  const std::string first_raw = slurp(out / "trajectory_raw.tum").substr(0, 9);
  CHECK(first_raw == "0.000000 ");
  CHECK(v.find("loop_list") != nullptr);
  CHECK(v.find("loop_list")->items().empty());  // loop closure off by default
}

TEST_CASE(
    "correct --loop-closure: 7-Scenes predictions (colour-histogram retrieval, ICP), loops lower the ATE") {
  if (!have_shared("data/7scenes-700")) return;
  const Built b = build_7scenes_predictions();
  auto run = [&](const std::string& extra, const char* name, sure::JsonValue* v) {
    const fs::path out = tmp_dir("apps_correct") / name;
    fs::remove_all(out);
    const AppRun r = run_suremap("correct --json --quiet --overwrite --no-map " + extra + " --predictions " +
                                     b.dir.string() + " --gt " + b.gt.string() + " --out " + out.string(),
                                 tmp_dir("apps_correct") / (std::string(name) + "_run"));
    INFO("stderr: " << r.err);
    REQUIRE(r.exit_code == 0);
    REQUIRE(sure::json_parse(r.out, v).ok());
    sure::JsonValue report;
    REQUIRE(sure::json_parse(slurp(out / "report.json"), &report).ok());
    CHECK(json_number(report, "loops") == json_number(*v, "loops"));
    CHECK(count_lines(slurp(out / "trajectory.tum")) == kFrames);
  };
  sure::JsonValue off, on;
  run("", "loops_off", &off);
  run("--loop-closure", "loops_on", &on);
  const double ate_off = json_number(off, "ate_sim3"), ate_on = json_number(on, "ate_sim3");
  const int loops = static_cast<int>(json_number(on, "loops"));
  const sure::JsonValue* list = on.find("loop_list");
  REQUIRE(list != nullptr);
  int accepted = 0, reasons = 0;
  for (const sure::JsonValue& l : list->items()) {
    const double i = json_number(l, "i"), j = json_number(l, "j");
    CHECK(i < j);
    CHECK(j - i > 50);  // the default --loop-min-gap: one window stride (10 keyframes of 5 frames)
    const sure::JsonValue* acc = l.find("accepted");
    REQUIRE(acc != nullptr);
    accepted += acc->as_bool();
    const sure::JsonValue* why = l.find("reason");
    REQUIRE(why != nullptr);
    reasons += !why->as_string().empty();
  }
  MESSAGE("7-Scenes correct: ATE " << ate_off << " m without loop closure, " << ate_on << " m with (" << loops
                                   << " of " << list->items().size() << " loops accepted)");
  CHECK(json_number(off, "loops") == 0);
  CHECK(loops > 0);
  CHECK(accepted == loops);
  CHECK(reasons == static_cast<int>(list->items().size()));
  CHECK(json_number(on, "loop_candidates") == static_cast<double>(list->items().size()));
  CHECK(ate_on < ate_off);
}

TEST_CASE("correct: bad input gives one line, exit code 2 and no output") {
  struct Case {
    const char* name;
    void (*breakit)(const fs::path&);
    const char* expect;  // a word the message must contain
  };
  const Case cases[] = {
      {"missing_meta", [](const fs::path& d) { fs::remove(d / "meta.json"); }, "meta.json"},
      {"bad_json", [](const fs::path& d) { write_text(d / "meta.json", "{\"width\": 32, \"height\": "); },
       "JSON"},
      {"missing_key",
       [](const fs::path& d) { write_text(d / "meta.json", "{\"width\": 32, \"height\": 24}"); }, "fx"},
      {"missing_depth", [](const fs::path& d) { fs::remove(d / "depth" / frame_name(5, ".pfm")); }, "depth"},
      {"mixed_size",
       [](const fs::path& d) {
         write_pfm(d / "depth" / frame_name(3, ".pfm"), 16, 12, std::vector<float>(192, 2.0f));
       },
       "16x12"},
      {"nan_depth",
       [](const fs::path& d) {
         std::vector<float> v(32 * 24, 2.0f);
         v[100] = std::nanf("");
         write_pfm(d / "depth" / frame_name(4, ".pfm"), 32, 24, v);
       },
       "non-finite"},
      {"bad_poses", [](const fs::path& d) { write_text(d / "poses.tum", "0 1 2 3\n"); }, "poses.tum"},
      {"missing_dir", [](const fs::path& d) { fs::remove_all(d); }, "does not exist"},
  };
  for (const Case& c : cases) {
    SUBCASE(c.name) {
      const fs::path dir = small_predictions(c.name);
      c.breakit(dir);
      const fs::path out = tmp_dir("apps_correct_bad") / (std::string(c.name) + "_out");
      fs::remove_all(out);
      const AppRun r = run_suremap("correct --quiet --predictions " + dir.string() + " --out " + out.string(),
                                   out.string() + "_run");
      CAPTURE(r.err);
      CHECK(r.exit_code == 2);
      CHECK(count_lines(r.err) == 1);
      CHECK(r.err.find(c.expect) != std::string::npos);
      CHECK(!fs::exists(out));
    }
  }
  SUBCASE("non-empty output without --overwrite") {
    const fs::path dir = small_predictions("ok");
    const fs::path out = tmp_dir("apps_correct_bad") / "nonempty_out";
    fs::remove_all(out);  // a previous test run left its --overwrite output here
    write_text(out / "keep.txt", "x");
    const AppRun r = run_suremap("correct --quiet --predictions " + dir.string() + " --out " + out.string(),
                                 out.string() + "_run");
    CHECK(r.exit_code == 2);
    CHECK(count_lines(r.err) == 1);
    CHECK(r.err.find("--overwrite") != std::string::npos);
    CHECK(!fs::exists(out / "trajectory.tum"));
    // ... and with --overwrite the small folder runs.
    const AppRun ok =
        run_suremap("correct --quiet --overwrite --predictions " + dir.string() + " --out " + out.string(),
                    out.string() + "_run2");
    CAPTURE(ok.err);
    CHECK(ok.exit_code == 0);
    CHECK(count_lines(slurp(out / "trajectory.tum")) == 8);
  }
  SUBCASE("--loop-closure without descriptors or images") {
    const fs::path dir = small_predictions("no_desc");
    const fs::path out = tmp_dir("apps_correct_bad") / "no_desc_out";
    fs::remove_all(out);
    const AppRun r =
        run_suremap("correct --quiet --loop-closure --predictions " + dir.string() + " --out " + out.string(),
                    out.string() + "_run");
    CAPTURE(r.err);
    CHECK(r.exit_code == 2);
    CHECK(count_lines(r.err) == 1);
    CHECK(r.err.find("--loop-closure needs") != std::string::npos);
    CHECK(!fs::exists(out));
  }
  SUBCASE("--loop-closure with descriptor files (a truncated one is refused)") {
    const fs::path dir = small_predictions("desc");
    for (int k = 0; k < 8; ++k) {
      const std::vector<float> d = {1.0f, 0.5f * k, 0.25f, -1.0f};
      write_text(dir / "descriptors" / frame_name(k, ".bin"),
                 std::string(reinterpret_cast<const char*>(d.data()), d.size() * sizeof(float)));
    }
    const fs::path out = tmp_dir("apps_correct_bad") / "desc_out";
    fs::remove_all(out);
    const AppRun ok = run_suremap("correct --quiet --json --loop-closure --loop-min-gap 2 --predictions " +
                                      dir.string() + " --out " + out.string(),
                                  out.string() + "_run");
    CAPTURE(ok.err);
    REQUIRE(ok.exit_code == 0);
    sure::JsonValue v;
    REQUIRE(sure::json_parse(ok.out, &v).ok());
    CHECK(v.find("loop_closure")->as_string().find("descriptors") != std::string::npos);
    CHECK(v.find("loop_list") != nullptr);
    write_text(dir / "descriptors" / frame_name(3, ".bin"), "abcde");  // 5 bytes: not float32
    fs::remove_all(out);
    const AppRun bad =
        run_suremap("correct --quiet --loop-closure --predictions " + dir.string() + " --out " + out.string(),
                    out.string() + "_run2");
    CAPTURE(bad.err);
    CHECK(bad.exit_code == 2);
    CHECK(count_lines(bad.err) == 1);
    CHECK(bad.err.find("float32") != std::string::npos);
    CHECK(!fs::exists(out));
  }
  SUBCASE("--help") {
    const AppRun r = run_suremap("correct --help", tmp_dir("apps_correct_bad") / "help");
    CHECK(r.exit_code == 0);
    CHECK(r.out.find("meta.json") != std::string::npos);
  }
}

TEST_CASE("correct reads images as run does: one reader, EXIF orientation applied (a rotated JPEG)") {
  const fs::path base = tmp_dir("apps_correct_exif"), dir = base / "pred", out = base / "out";
  write_wall_predictions(dir);  // 32 × 24 maps
  // Each frame's image stored as a 24 × 32 JPEG tagged "rotate 90° clockwise to view" (orientation 6), as a
  // phone held upright writes it: upright it is 32 × 24, the size of the maps.
  std::vector<uint8_t> rgb(24 * 32 * 3);
  for (size_t i = 0; i < rgb.size(); ++i) rgb[i] = static_cast<uint8_t>((i * 7) % 251);
  const std::string jpg = jpeg_with_orientation(24, 32, rgb, 6);
  sure::ImageU8 upright;
  REQUIRE(
      sure::decode_image(reinterpret_cast<const uint8_t*>(jpg.data()), jpg.size(), "rotated.jpg", &upright)
          .ok());
  CHECK(upright.width == 32);  // the reader of run's preprocessing applies the orientation
  CHECK(upright.height == 24);
  for (int k = 0; k < 8; ++k) write_text(dir / "images" / frame_name(k, ".jpg"), jpg);
  fs::remove_all(out);
  const AppRun r =
      run_suremap("correct --quiet --predictions " + dir.string() + " --out " + out.string(), base / "run");
  INFO("stderr: " << r.err);
  CHECK(r.exit_code == 0);  // a reader ignoring the orientation would see 24 × 32 images and refuse them
}

TEST_CASE("correct --uncertainty consistency: σ from depth reprojection when the folder has none") {
  const fs::path pred = small_predictions("consistency");
  const fs::path out = tmp_dir("apps_correct") / "consistency";
  fs::remove_all(out);
  const AppRun r =
      run_suremap("correct --json --quiet --uncertainty consistency --save-uncertainty --predictions " +
                      pred.string() + " --out " + out.string(),
                  tmp_dir("apps_correct") / "consistency_run");
  INFO("stderr: " << r.err);
  REQUIRE(r.exit_code == 0);
  sure::JsonValue report;
  REQUIRE(sure::json_parse(slurp(out / "report.json"), &report).ok());
  const sure::JsonValue* src = report.find("uncertainty_source");
  REQUIRE(src != nullptr);
  CHECK(src->as_string().rfind("consistency", 0) == 0);
  CHECK(fs::exists(out / "uncertainty" / "000001.png"));
  const AppRun bad = run_suremap("correct --quiet --uncertainty magic --predictions " + pred.string() +
                                     " --out " + (out / "bad").string(),
                                 tmp_dir("apps_correct") / "consistency_bad");
  CHECK(bad.exit_code == 2);
  CHECK(bad.err.find("--uncertainty must be predictions or consistency") != std::string::npos);
}
