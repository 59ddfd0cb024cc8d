// Streams without an end (issue 13): the automatic KV keyframe rule, y4m input (file, stdin, malformed),
// windowed restarts past the kept-frame budget, SIGINT on a live run. On the golden tiny model (random
// weights + σ head) with a 24-frame clip; the long-stream memory figures are measured outside CI (docs/streaming.md).
#include <doctest/doctest.h>
#include <stb_image.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "apps/suremap/sources/kv_keyframes.h"
#include "tests/apps/app_runner.h"
#include "tests/apps/tiny_model.h"

namespace fs = std::filesystem;
using namespace sure::test;

TEST_CASE("kv keyframes: auto = every ceil(L/320)-th frame for a known length, adaptive for a live stream") {
  using sure::app::KvKeyframer;
  CHECK(KvKeyframer(0, 24).session_interval() == 1);
  CHECK(KvKeyframer(0, 320).session_interval() == 1);
  CHECK(KvKeyframer(0, 321).session_interval() == 2);
  CHECK(KvKeyframer(0, 640).session_interval() == 2);
  CHECK(KvKeyframer(0, 641).session_interval() == 3);
  CHECK(KvKeyframer(0, 4541).session_interval() == 15);  // KITTI 00: 8 + 4533 / 15 ≈ 311 kept frames
  CHECK(KvKeyframer(3, 10000).session_interval() == 3);  // an explicit N is kept as is
  // run's default session (n + kKeptTarget kept frames) holds every input of known length: no restart.
  for (const int n : {1, 8, 64})
    for (int L = 1; L <= 20000; L += (L < 2000 ? 1 : 37)) {
      const int N = KvKeyframer(0, L).session_interval();
      const int kept = std::min(L, n) + std::max(0, (L - n + N - 1) / N);
      if (kept > n + KvKeyframer::kKeptTarget)
        FAIL_CHECK("n " << n << ", " << L << " frames: " << kept << " kept");
    }
  CHECK(!KvKeyframer(0, 4541).adaptive());
  CHECK(!KvKeyframer(1, -1).adaptive());
  REQUIRE(KvKeyframer(0, -1).adaptive());

  // Live: a plane 2 m in front of a 64 × 48 camera (f = 50 px). Standing still, a frame is kept every
  // kMaxGap frames; moving 0.2 m sideways per frame (~5 px of flow), once the flow to the last kept frame
  // passes 5 % of the width (3.2 px).
  const int w = 64, h = 48;
  const std::vector<float> depth(w * h, 2.0f);
  const sure::core::Pinhole K{50, 50, 32, 24};
  for (const double speed : {0.0, 0.2}) {
    CAPTURE(speed);
    KvKeyframer k(0, -1);
    std::vector<int> kept;
    for (int pos = 0; pos < 100; ++pos) {
      const bool keep = pos < 2 || k.Next(pos) == sure::KeyframeChoice::keep;  // 2 scale frames
      Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
      T.translation().x() = speed * pos;
      k.Observe(pos, T, K, w, h, depth, keep);
      if (keep) kept.push_back(pos);
    }
    for (size_t i = 1; i < kept.size(); ++i) {
      CHECK(kept[i] - kept[i - 1] <= KvKeyframer::kMaxGap);
      if (speed > 0) CHECK(kept[i] - kept[i - 1] == (i == 1 ? 1 : 2));  // flow known one frame late
    }
    if (speed == 0) CHECK(kept.size() == 2 + (99 - 1) / KvKeyframer::kMaxGap);
  }
}

namespace {

const char* kOpts = " --quiet --width 224 --scale-frames 2 --kv-window 3 --threads 2";
constexpr int kFrames = 24;

// One y4m 4:4:4 full-range frame of an RGB image (JPEG's YCbCr; the exact inverse does not matter here).
std::string YuvFrame(const unsigned char* rgb, int w, int h) {
  std::string y(static_cast<size_t>(w) * h, 0), u = y, v = y;
  for (int i = 0; i < w * h; ++i) {
    const double r = rgb[3 * i], g = rgb[3 * i + 1], b = rgb[3 * i + 2];
    auto clip = [](double x) { return static_cast<char>(std::lround(std::fmin(255, std::fmax(0, x)))); };
    y[i] = clip(0.299 * r + 0.587 * g + 0.114 * b);
    u[i] = clip(128 - 0.168736 * r - 0.331264 * g + 0.5 * b);
    v[i] = clip(128 + 0.5 * r - 0.418688 * g - 0.081312 * b);
  }
  return "FRAME\n" + y + u + v;
}

// The golden frames played forward and back (0..11, 10..1, 0, 1, ...) as y4m frames; *header the stream
// header.
std::vector<std::string> clip_frames(std::string* header, int count = kFrames) {
  const fs::path src = shared_dir() / "golden/lingbot-tiny-a/frames";
  std::vector<std::string> frames;
  for (int i = 0; i < count; ++i) {
    const int p = i % 22, k = p < 12 ? p : 22 - p;
    char name[32];
    std::snprintf(name, sizeof name, "%03d.png", k);
    int w = 0, h = 0, c = 0;
    unsigned char* px = stbi_load((src / name).string().c_str(), &w, &h, &c, 3);
    REQUIRE(px);
    *header = "YUV4MPEG2 W" + std::to_string(w) + " H" + std::to_string(h) +
              " F10:1 Ip A1:1 C444 XCOLORRANGE=FULL\n";
    frames.push_back(YuvFrame(px, w, h));
    stbi_image_free(px);
  }
  return frames;
}

fs::path write_clip(const std::string& name, const std::string& bytes) {
  const fs::path p = tmp_dir("apps_stream") / name;
  std::ofstream(p, std::ios::binary) << bytes;
  return p;
}

sure::JsonValue report(const fs::path& out) {
  sure::JsonValue v;
  REQUIRE(sure::json_parse(slurp(out / "report.json"), &v).ok());
  return v;
}

std::string source_str(const sure::JsonValue& rep, const char* key) {
  const sure::JsonValue* x = rep.find("source")->find(key);
  return x && x->is_string() ? x->as_string() : "";
}

// Every output of a finished run is there, complete and consistent with `frames`.
void check_outputs(const fs::path& out, int frames) {
  CHECK(count_lines(slurp(out / "trajectory.tum")) == frames);
  CHECK(count_lines(slurp(out / "trajectory_raw.tum")) == frames);
  CHECK(count_lines(slurp(out / "trajectory.kitti")) == frames);
  CHECK(count_lines(slurp(out / "frames.jsonl")) == frames);
  CHECK(slurp(out / "trajectory.tum").find("nan") == std::string::npos);
  const std::string ply = slurp(out / "points.ply");
  REQUIRE(ply.rfind("ply\nformat binary_little_endian 1.0\nelement vertex ", 0) == 0);
  const long long n = std::atoll(ply.c_str() + ply.find("element vertex ") + 15);
  const size_t body = ply.find("end_header\n") + 11;
  CHECK(ply.size() - body == static_cast<size_t>(n) * 15);
  CHECK(json_number(report(out), "frames") == frames);
  CHECK(fs::exists(out / "report.html"));
  CHECK_FALSE(has_temp_file(out));
}

}  // namespace

TEST_CASE("run: y4m file and stdin, default (auto) KV keyframes") {
  if (!have_shared("golden/lingbot-tiny-a")) return;
  std::string header;
  const std::vector<std::string> frames = clip_frames(&header);
  std::string all = header;
  for (const std::string& f : frames) all += f;
  const fs::path clip = write_clip("clip.y4m", all), model = tiny_model();
  const fs::path base = tmp_dir("apps_stream");

  const fs::path out_file = base / "y4m_file";
  fs::remove_all(out_file);
  const AppRun a = run_suremap(
      "run --model " + model.string() + " --images " + clip.string() + " --out " + out_file.string() + kOpts,
      base / "y4m_file_run");
  INFO("stderr: " << a.err);
  REQUIRE(a.exit_code == 0);
  check_outputs(out_file, kFrames);
  const sure::JsonValue ra = report(out_file);
  CHECK(source_str(ra, "kv_keyframe_rule") == "auto: known length");  // the file's length is known
  CHECK(json_number(*ra.find("source"), "kv_keyframe_interval") == 1);
  CHECK(json_number(*ra.find("source"), "kv_kept_frames") == kFrames);
  CHECK(source_str(ra, "stopped") == "end of input");
  CHECK(source_str(ra, "images").rfind("y4m", 0) == 0);

  const fs::path out_stdin = base / "y4m_stdin";
  fs::remove_all(out_stdin);
  const AppRun b = run_suremap("run --model " + model.string() + " --images - --out " + out_stdin.string() +
                                   kOpts + " < " + clip.string(),
                               base / "y4m_stdin_run");
  INFO("stderr: " << b.err);
  REQUIRE(b.exit_code == 0);
  check_outputs(out_stdin, kFrames);
  const sure::JsonValue rb = report(out_stdin);
  CHECK(source_str(rb, "kv_keyframe_rule").rfind("auto: adaptive", 0) == 0);  // stdin: unknown length
  CHECK(json_number(*rb.find("source"), "kv_kept_frames") < kFrames);
  CHECK(json_number(*rb.find("source"), "dropped_frames") == 0);
}

TEST_CASE("run: a malformed y4m stream ends with one line, exit code 2, the good frames' outputs kept") {
  if (!have_shared("golden/lingbot-tiny-a")) return;
  std::string header;
  const std::vector<std::string> frames = clip_frames(&header);
  const fs::path model = tiny_model(), base = tmp_dir("apps_stream");
  std::string trunc = header, resized = header;
  for (int i = 0; i < 10; ++i) trunc += frames[i];
  trunc += frames[10].substr(0, frames[10].size() / 2);
  for (int i = 0; i < 5; ++i) resized += frames[i];
  resized += "YUV4MPEG2 W112 H84 C444\n" + frames[5];
  struct Case {
    const char* name;
    std::string bytes;
    int good;
    const char* message;
  };
  for (const Case& c : {Case{"truncated", trunc, 10, "frame 10 truncated"},
                        Case{"resized", resized, 5, "frame 5: a new stream header (112x84 after"},
                        Case{"bad_header", "YUV4MPEG2 W64 C444\n", 0, "lacks W or H"}}) {
    CAPTURE(std::string(c.name));
    const fs::path clip = write_clip(std::string(c.name) + ".y4m", c.bytes), out = base / c.name;
    fs::remove_all(out);
    const AppRun r = run_suremap(
        "run --model " + model.string() + " --images - --out " + out.string() + kOpts + " < " + clip.string(),
        base / (std::string(c.name) + "_run"));
    CHECK(r.exit_code == 2);
    CHECK(count_lines(r.err) == 1);
    CHECK(r.err.find(c.message) != std::string::npos);
    if (c.good == 0) {
      CHECK(!fs::exists(out));  // nothing is written before the header is good
      continue;
    }
    check_outputs(out, c.good);
    CHECK(source_str(report(out), "stopped").rfind("input error: ", 0) == 0);
  }
}

TEST_CASE("run: past the kept-frame budget, windowed restarts; the frames before the first are unchanged") {
  if (!have_shared("golden/lingbot-tiny-a")) return;
  const fs::path model = tiny_model(), base = tmp_dir("apps_stream");
  std::string header;
  const std::vector<std::string> frames = clip_frames(&header);
  std::string all = header;
  for (const std::string& f : frames) all += f;
  const fs::path clip = write_clip("clip.y4m", all);
  const int budget = 6;
  std::string raw[2];
  for (int k = 0; k < 2; ++k) {
    const fs::path out = base / (k ? "restart" : "no_restart");
    fs::remove_all(out);
    const std::string opts = std::string(kOpts) + " --kv-keyframe-interval 1" +
                             (k ? " --kv-max-frames " + std::to_string(budget) : std::string());
    const AppRun r = run_suremap(
        "run --model " + model.string() + " --images " + clip.string() + " --out " + out.string() + opts,
        base / (k ? "restart_run" : "no_restart_run"));
    INFO("stderr: " << r.err);
    REQUIRE(r.exit_code == 0);
    check_outputs(out, kFrames);
    raw[k] = slurp(out / "trajectory_raw.tum");
    const sure::JsonValue rep = report(out);
    const sure::JsonValue& src = *rep.find("source");
    const auto& restarts = src.find("restarts")->items();
    if (k == 0) {
      CHECK(restarts.empty());
      CHECK(json_number(src, "kv_kept_frames") == kFrames);
      continue;
    }
    // Kept frames 0..5, then a new session every 4 kept frames (2 of the 6 are the overlap): at 6, 10, ...
    CHECK(json_number(src, "kv_kept_frames") <= budget);
    REQUIRE(restarts.size() == 5);  // at 6, 10, 14, 18, 22
    for (size_t i = 0; i < restarts.size(); ++i) {
      const sure::JsonValue& x = restarts[i];
      CHECK(json_number(x, "at_frame") == 6 + 4 * static_cast<double>(i));
      CHECK(json_number(x, "kept_before") == budget);
      const auto& ov = x.find("overlap_frames")->items();
      REQUIRE(ov.size() == 2);
      CHECK(ov[1].as_double() == json_number(x, "at_frame") - 1);
      CHECK(json_number(x, "scale") > 0);
    }
  }
  // Within the budget nothing changes: the first 6 raw poses are the same text.
  std::istringstream a(raw[0]), b(raw[1]);
  std::string la, lb;
  for (int i = 0; i < kFrames; ++i) {
    std::getline(a, la);
    std::getline(b, lb);
    if (i < budget) CHECK(la == lb);
  }
  CHECK(raw[0] != raw[1]);
}

TEST_CASE("run: the corrector's settled poses spilled to disk give the outputs of the resident chain") {
  if (!have_shared("golden/lingbot-tiny-a")) return;
  const int n = 200;
  std::string header;
  const std::vector<std::string> frames = clip_frames(&header, n);
  std::string all = header;
  for (const std::string& f : frames) all += f;
  const fs::path clip = write_clip("long.y4m", all), model = tiny_model(), base = tmp_dir("apps_stream");
  // A window every 4 fixed keyframes (20 frames): anchors from frame 47.5 on, the first frames spilled at
  // about frame 135. Loop closure keeps the chain resident; a retrieval gap longer than the stream makes
  // it find no loop, so its poses are the chain's.
  const std::string opts = " --quiet --width 112 --threads 2 --kf-window-every 4";
  const char* names[] = {"spilled", "resident"};
  for (int k = 0; k < 2; ++k) {
    const fs::path out = base / names[k];
    fs::remove_all(out);
    const AppRun r =
        run_suremap("run --model " + model.string() + " --images - --out " + out.string() + opts +
                        (k ? " --loop-closure --loop-min-gap 1000000" : "") + " < " + clip.string(),
                    base / (std::string(names[k]) + "_run"));
    INFO("stderr: " << r.err);
    REQUIRE(r.exit_code == 0);
    check_outputs(out, n);
    CHECK(json_number(*report(out).find("pipeline"), "scale_anchors") >= 5);
  }
  for (const char* f : {"trajectory.tum", "trajectory.kitti", "trajectory_raw.tum", "points.ply"}) {
    const bool same = slurp(base / "spilled" / f) == slurp(base / "resident" / f);
    CHECK_MESSAGE(same, f);
  }
}

TEST_CASE("run: SIGINT ends a live y4m run cleanly, the outputs of the frames seen complete") {
  if (!have_shared("golden/lingbot-tiny-a")) return;
  std::string header;
  const std::vector<std::string> frames = clip_frames(&header);
  std::string all = header;
  for (const std::string& f : frames) all += f;
  const fs::path clip = write_clip("clip.y4m", all), model = tiny_model(), base = tmp_dir("apps_stream");
  const fs::path out = base / "sigint", rc = base / "sigint.rc";
  fs::remove_all(out);
  fs::remove(rc);
  // The stream does not end (the writer keeps the pipe open for 30 s after the clip); SIGINT once the run
  // has streamed for 3 s.
  const std::string script =
      "( cat " + clip.string() + "; sleep 30 ) 2>/dev/null | " + (bin_dir() / "suremap").string() +
      " run --model " + model.string() + " --images - --out " + out.string() + kOpts + " > " + base.string() +
      "/sigint.stdout 2> " + base.string() + "/sigint.stderr & pid=$!; " + "for i in $(seq 1 600); do [ -d " +
      out.string() + " ] && break; sleep 0.1; done; " + "sleep 3; kill -INT $pid; wait $pid; echo $? > " +
      rc.string();
  REQUIRE(std::system(("bash -c '" + script + "'").c_str()) == 0);
  INFO("stderr: " << slurp(base / "sigint.stderr"));
  CHECK(std::atoi(slurp(rc).c_str()) == 0);
  const sure::JsonValue rep = report(out);
  const int seen = static_cast<int>(json_number(rep, "frames"));
  MESSAGE(seen << " frames streamed before SIGINT");
  CHECK(seen >= 1);
  check_outputs(out, seen);
  CHECK(source_str(rep, "stopped") == "signal");
}
