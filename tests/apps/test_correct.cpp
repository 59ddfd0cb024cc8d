// suremap correct end to end on predictions built from real 7-Scenes data (ground-truth depth and poses with
// simulated model errors: segment-wise translation scale drift, translation noise, a few bad frames, depth
// noise; keyframe windows from the ground truth at another scale), and its refusal of bad input.
#include <doctest/doctest.h>
#include <stb_image.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>

#include "surecore/lie.h"
#include "tests/apps/app_runner.h"
#include "tests/apps/predictions_writer.h"

namespace fs = std::filesystem;
using namespace sure::test;

namespace {

constexpr int kStep = 2;      // every 2nd 7-Scenes frame
constexpr int kFrames = 350;  // 700 source frames
constexpr int kSub = 4;       // every 4th pixel: 160 x 120

Eigen::Isometry3d read_pose(const fs::path& p) {
  std::ifstream f(p);
  Eigen::Matrix4d M;
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) f >> M(r, c);
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = sure::core::so3_orthonormalize(M.topLeftCorner<3, 3>());
  T.translation() = M.topRightCorner<3, 1>();
  return T;
}

// Ground-truth depth [m] subsampled by kSub (0 invalid).
std::vector<float> read_depth(const fs::path& p, int* w, int* h) {
  int W = 0, H = 0, c = 0;
  stbi_us* px = stbi_load_16(p.string().c_str(), &W, &H, &c, 1);
  REQUIRE(px);
  *w = W / kSub;
  *h = H / kSub;
  std::vector<float> d(static_cast<size_t>(*w) * *h);
  for (int y = 0; y < *h; ++y)
    for (int x = 0; x < *w; ++x) {
      const stbi_us v = px[static_cast<size_t>(y * kSub) * W + x * kSub];
      d[static_cast<size_t>(y) * *w + x] = v == 0 || v == 65535 || v > 10000 ? 0.0f : v / 1000.0f;
    }
  stbi_image_free(px);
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
  if (fs::exists(b.dir / "done")) return b;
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
        const double noise = is_bad ? 0.10 : 0.01;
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
  write_text(b.dir / "done", "");
  return b;
}

// A small synthetic predictions folder (a camera sliding in front of a wall), for the bad-input cases.
fs::path small_predictions(const std::string& name) {
  const fs::path dir = tmp_dir("apps_correct_bad") / name;
  fs::remove_all(dir);
  const int w = 32, h = 24, n = 8;
  write_text(dir / "meta.json", meta_json(w, h, 30, 30, 16, 12));
  std::vector<int> idx;
  std::vector<Eigen::Isometry3d> poses;
  for (int k = 0; k < n; ++k) {
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.translation() = Eigen::Vector3d(0.02 * k, 0, 0);
    idx.push_back(k);
    poses.push_back(T);
    write_pfm(dir / "depth" / frame_name(k, ".pfm"), w, h, std::vector<float>(w * h, 2.0f));
  }
  write_text(dir / "poses.tum", tum_text(idx, poses));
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
  SUBCASE("--help") {
    const AppRun r = run_suremap("correct --help", tmp_dir("apps_correct_bad") / "help");
    CHECK(r.exit_code == 0);
    CHECK(r.out.find("meta.json") != std::string::npos);
  }
}
