// suremap run end to end on the golden tiny LingBot-Map (random weights, with the tiny σ head merged): every
// output kind is written and valid, a keyframe window runs, and the raw trajectory equals `suremap infer`'s
// c2w for the same frames and streaming options. Also: bench model's number flags fail cleanly.
#include <doctest/doctest.h>
#include <stb_image.h>

#include <Eigen/Geometry>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>

#include "tests/apps/app_runner.h"
#include "tests/apps/predictions_writer.h"
#include "tests/apps/tiny_model.h"
#include "weights_tools/convert.h"

namespace fs = std::filesystem;
using namespace sure::test;

namespace {

const char* kStreamOpts = " --width 224 --scale-frames 2 --window 3 --keyframe-interval 2 --threads 2";
// A short keyframe schedule so that 24 frames hold two windows (keyframes every 2 frames, windows of 6).
const char* kKeyframeOpts = " --kf-interval 2 --kf-window-size 6 --kf-window-every 3";
constexpr int kFrames = 24;

// kFrames frames: the 12 golden frames played forward and back (a camera sweeping to and fro).
fs::path frames_dir() {
  const fs::path src = shared_dir() / "golden/lingbot-tiny-a/frames";
  const fs::path dir = tmp_dir("apps_run/frames");
  if (fs::exists(dir / "000023.png")) return dir;
  for (int i = 0; i < kFrames; ++i) {
    const int period = 22, p = i % period, k = p < 12 ? p : 22 - p;  // 0..11, 10..1, 0..
    char from[32], to[32];
    std::snprintf(from, sizeof from, "%03d.png", k);
    std::snprintf(to, sizeof to, "%06d.png", i);
    fs::copy_file(src / from, dir / to, fs::copy_options::overwrite_existing);
  }
  return dir;
}

// c2w [S,3,4] float32 of a safetensors file written by `suremap infer`.
std::vector<float> read_c2w(const fs::path& p, int* frames) {
  const std::string bytes = slurp(p);
  REQUIRE(bytes.size() > 8);
  uint64_t n = 0;
  std::memcpy(&n, bytes.data(), 8);
  sure::JsonValue h;
  REQUIRE(sure::json_parse(bytes.substr(8, n), &h).ok());
  const sure::JsonValue* t = h.find("c2w");
  REQUIRE(t);
  const auto& off = t->find("data_offsets")->items();
  *frames = static_cast<int>(t->find("shape")->items()[0].as_int());
  std::vector<float> v((off[1].as_int() - off[0].as_int()) / 4);
  std::memcpy(v.data(), bytes.data() + 8 + n + off[0].as_int(), v.size() * 4);
  return v;
}

}  // namespace

TEST_CASE("run: golden tiny model, every output valid, raw trajectory = suremap infer") {
  if (!have_shared("golden/lingbot-tiny-a")) return;
  const fs::path model = tiny_model(), frames = frames_dir();
  const fs::path out = tmp_dir("apps_run") / "out";
  fs::remove_all(out);
  const AppRun r =
      run_suremap("run --json --quiet --save-depth --save-uncertainty --model " + model.string() +
                      " --images " + frames.string() + " --out " + out.string() + kStreamOpts + kKeyframeOpts,
                  tmp_dir("apps_run") / "run");
  INFO("stderr: " << r.err);
  REQUIRE(r.exit_code == 0);
  sure::JsonValue v;
  REQUIRE(sure::json_parse(r.out, &v).ok());
  CHECK(json_number(v, "frames") == kFrames);
  const sure::JsonValue* src = v.find("uncertainty_source");
  REQUIRE(src);
  CHECK(src->as_string().find("head") != std::string::npos);
  CHECK(json_number(v, "windows_run") >= 1);
  CHECK(std::isfinite(json_number(v, "correction_overhead")));

  CHECK(count_lines(slurp(out / "trajectory.tum")) == kFrames);
  CHECK(count_lines(slurp(out / "trajectory.kitti")) == kFrames);
  const std::string raw_tum = slurp(out / "trajectory_raw.tum");
  CHECK(count_lines(raw_tum) == kFrames);
  sure::JsonValue report;
  REQUIRE(sure::json_parse(slurp(out / "report.json"), &report).ok());
  CHECK(report.find("per_frame") != nullptr);
  const std::string ply = slurp(out / "points.ply");
  CHECK(ply.rfind("ply\nformat binary_little_endian 1.0\n", 0) == 0);
  const std::string png = slurp(out / "depth" / "000017.png");
  CHECK(
      stbi_is_16_bit_from_memory(reinterpret_cast<const stbi_uc*>(png.data()), static_cast<int>(png.size())));
  int w = 0, h = 0, c = 0;
  CHECK(stbi_info_from_memory(reinterpret_cast<const stbi_uc*>(png.data()), static_cast<int>(png.size()), &w,
                              &h, &c));
  CHECK(w == 224);
  CHECK(h == 168);
  CHECK(fs::exists(out / "uncertainty" / "000017.png"));
  CHECK_FALSE(has_temp_file(out));

  // The same frames through `suremap infer`: its c2w must be the raw trajectory (TUM keeps 9 decimals).
  const fs::path dump = tmp_dir("apps_run") / "infer.safetensors";
  const AppRun inf = run_suremap("infer --model " + model.string() + " --frames " + frames.string() +
                                     " --dump " + dump.string() + kStreamOpts,
                                 tmp_dir("apps_run") / "infer");
  INFO("infer stderr: " << inf.err);
  REQUIRE(inf.exit_code == 0);
  int S = 0;
  const std::vector<float> c2w = read_c2w(dump, &S);
  REQUIRE(S == kFrames);
  std::istringstream in(raw_tum);
  double max_t = 0, max_r = 0;
  for (int i = 0; i < S; ++i) {
    double st, tx, ty, tz, qx, qy, qz, qw;
    in >> st >> tx >> ty >> tz >> qx >> qy >> qz >> qw;
    CHECK(st == i);
    const Eigen::Matrix3d R = Eigen::Quaterniond(qw, qx, qy, qz).normalized().toRotationMatrix();
    const float* m = c2w.data() + 12 * i;
    max_t = std::max({max_t, std::abs(tx - m[3]), std::abs(ty - m[7]), std::abs(tz - m[11])});
    for (int a = 0; a < 3; ++a)
      for (int b = 0; b < 3; ++b) max_r = std::max(max_r, std::abs(R(a, b) - m[4 * a + b]));
  }
  MESSAGE("raw vs infer: max |dt| " << max_t << ", max |dR| " << max_r);
  CHECK(max_t < 1e-6);  // 9-decimal TUM text of float32 values
  CHECK(max_r < 1e-5);  // float32 rotation -> quaternion -> rotation

  // surew diff reads infer's dumps: a dump against itself is identical (exit 0); the bf16 mode's dump
  // against the fp32 one differs (exit 1) by a largest relative figure of bf16's size: measured 7.1e-3
  // (depth; docs/precision.md has 5.9e-3 on the golden's own frames), pinned at 1e-2 (measured + 40 %).
  const AppRun same =
      run_tool("surew", "diff " + dump.string() + " " + dump.string(), tmp_dir("apps_run") / "d0");
  CHECK(same.exit_code == 0);
  CHECK(same.out.find("0 of ") == 0);
  const fs::path dump16 = tmp_dir("apps_run") / "infer_bf16.safetensors";
  REQUIRE(run_suremap("infer --precision bf16 --model " + model.string() + " --frames " + frames.string() +
                          " --dump " + dump16.string() + kStreamOpts,
                      tmp_dir("apps_run") / "infer16")
              .exit_code == 0);
  const AppRun d =
      run_tool("surew", "diff " + dump16.string() + " " + dump.string(), tmp_dir("apps_run") / "d1");
  INFO("diff: " << d.out << d.err);
  CHECK(d.exit_code == 1);
  const size_t at = d.out.find("largest max|d|/max|b| ");
  REQUIRE(at != std::string::npos);
  const double rel = std::atof(d.out.c_str() + at + std::strlen("largest max|d|/max|b| "));
  CHECK(rel > 0);
  CHECK(rel < 1e-2);
}

TEST_CASE("run --loop-closure: golden tiny model, loops retrieved, verified (window or ICP), outputs valid") {
  if (!have_shared("golden/lingbot-tiny-a")) return;
  const fs::path model = tiny_model(), frames = frames_dir();
  // The frames play 0..11, 10..1, 0, 1: frame 22 shows image 0 again, 20 image 2, ... (revisits > 8 apart).
  for (const char* verify : {"window", "icp"}) {
    CAPTURE(std::string(verify));
    const fs::path out = tmp_dir("apps_run") / (std::string("loop_") + verify);
    fs::remove_all(out);
    const AppRun r = run_suremap("run --json --quiet --loop-closure --loop-min-gap 8 --loop-verify " +
                                     std::string(verify) + " --model " + model.string() + " --images " +
                                     frames.string() + " --out " + out.string() + kStreamOpts + kKeyframeOpts,
                                 tmp_dir("apps_run") / (std::string("loop_run_") + verify));
    INFO("stderr: " << r.err);
    REQUIRE(r.exit_code == 0);
    sure::JsonValue v;
    REQUIRE(sure::json_parse(r.out, &v).ok());
    CHECK(json_number(v, "frames") == kFrames);
    const sure::JsonValue* src = v.find("loop_closure");
    REQUIRE(src);
    CHECK(src->as_string().find(std::string(verify) == "icp" ? "ICP" : "window") != std::string::npos);
    const sure::JsonValue* list = v.find("loop_list");
    REQUIRE(list);
    MESSAGE(std::string(verify) << ": " << json_number(v, "loops") << " of " << list->items().size()
                                << " loop candidates accepted");
    CHECK(!list->items().empty());  // the revisits are retrieved
    CHECK(json_number(v, "loop_candidates") == static_cast<double>(list->items().size()));
    int accepted = 0;
    for (const sure::JsonValue& l : list->items()) {
      CHECK(json_number(l, "j") - json_number(l, "i") > 8);
      const std::string why = l.find("reason")->as_string();
      CAPTURE(why);
      CHECK(!why.empty());
      CHECK(why != "pending");  // every request was answered by the end of the stream
      accepted += l.find("accepted")->as_bool();
    }
    CHECK(accepted == json_number(v, "loops"));
    const std::string tum = slurp(out / "trajectory.tum");
    CHECK(count_lines(tum) == kFrames);
    CHECK(tum.find("nan") == std::string::npos);
    CHECK(count_lines(slurp(out / "trajectory_raw.tum")) == kFrames);
    sure::JsonValue report;
    REQUIRE(sure::json_parse(slurp(out / "report.json"), &report).ok());
    CHECK(json_number(report, "loops") == json_number(v, "loops"));
    CHECK_FALSE(has_temp_file(out));
  }
  // Bad option values are refused before anything is written.
  const fs::path out = tmp_dir("apps_run") / "loop_bad";
  fs::remove_all(out);
  const AppRun bad = run_suremap("run --quiet --loop-closure --loop-verify magic --model " + model.string() +
                                     " --images " + frames.string() + " --out " + out.string(),
                                 tmp_dir("apps_run") / "loop_bad_run");
  CHECK(bad.exit_code == 2);
  CHECK(count_lines(bad.err) == 1);
  CHECK(bad.err.find("--loop-verify") != std::string::npos);
  CHECK(!fs::exists(out));
}

TEST_CASE("run: bad input gives one line and exit code 2") {
  const fs::path s = tmp_dir("apps_run") / "bad";
  const fs::path out = tmp_dir("apps_run") / "bad_out";
  fs::remove_all(out);
  const AppRun a =
      run_suremap("run --model /nonexistent.surew --images /nonexistent --out " + out.string(), s);
  CHECK(a.exit_code == 2);
  CHECK(count_lines(a.err) == 1);
  CHECK(!fs::exists(out));
  if (have_shared("golden/lingbot-tiny-a")) {
    const AppRun b = run_suremap(
        "run --model /nonexistent.surew --images " + frames_dir().string() + " --out " + out.string(), s);
    CHECK(b.exit_code == 2);
    CHECK(count_lines(b.err) == 1);
    CHECK(!fs::exists(out));
  }
  const AppRun h = run_suremap("run --help", s);
  CHECK(h.exit_code == 0);
  CHECK(h.out.find("--uncertainty") != std::string::npos);
  CHECK(h.out.find("--kv-dtype") != std::string::npos);
  for (const char* cmd : {"run --images /nonexistent --out /nonexistent", "infer --frames /x --dump /x.st"}) {
    CAPTURE(cmd);
    const AppRun k = run_suremap(std::string(cmd) + " --model /nonexistent.surew --kv-dtype q4", s);
    CHECK(k.exit_code == 2);
    CHECK(count_lines(k.err) == 1);
    CHECK(k.err.find("--kv-dtype must be f32, bf16 or q8") != std::string::npos);
  }
}

TEST_CASE("bench model: a malformed number is one line and exit code 2, not an abort") {
  const fs::path s = tmp_dir("apps_run") / "bench_bad";
  if (run_suremap("bench model --help", s).exit_code != 0) {
    std::printf("SKIP: suremap built without the benchmarks (SURE_BENCH=OFF)\n");
    return;
  }
  for (const char* flags : {"--width abc", "--threads 0", "--frames -3", "--window 1x"}) {
    CAPTURE(flags);
    const AppRun a = run_suremap(std::string("bench model --model /nonexistent.surew ") + flags, s);
    CHECK(a.exit_code == 2);
    CHECK(count_lines(a.err) == 1);
    CHECK(a.err.find("must be an integer") != std::string::npos);
  }
}

namespace {

// The top-level keys of a report.json, in order.
std::vector<std::string> report_keys(const fs::path& report) {
  sure::JsonValue v;
  REQUIRE(sure::json_parse(slurp(report), &v).ok());
  std::vector<std::string> keys;
  for (const auto& [k, x] : v.members()) keys.push_back(k);
  return keys;
}

fs::path wall_predictions() {
  const fs::path dir = tmp_dir("apps_report") / "wall";
  write_wall_predictions(dir);
  return dir;
}

}  // namespace

TEST_CASE("report.json: run, correct and demo share one schema (README, apps/suremap/outputs/report.h)") {
  const std::vector<std::string> schema = {"command",
                                           "version",
                                           "input",
                                           "frames",
                                           "width",
                                           "height",
                                           "uncertainty_source",
                                           "source",
                                           "windows_run",
                                           "scale_anchors",
                                           "gn_edges_run",
                                           "gn_edges_accepted",
                                           "loop_closure",
                                           "loops",
                                           "loop_candidates",
                                           "loop_list",
                                           "ate_pairs",
                                           "ate_raw_sim3",
                                           "ate_gn_sim3",
                                           "ate_scale_sim3",
                                           "ate_sim3",
                                           "ate_reduction",
                                           "ate_stages_sim3",
                                           "seconds",
                                           "fps",
                                           "source_ms_per_frame",
                                           "correction_ms_per_frame",
                                           "correction_overhead",
                                           "peak_rss_bytes",
                                           "pipeline",
                                           "per_frame"};
  const fs::path base = tmp_dir("apps_report");
  const fs::path demo = base / "demo", correct = base / "correct", run = base / "run";
  fs::remove_all(demo);
  fs::remove_all(correct);
  fs::remove_all(run);
  REQUIRE(run_suremap("demo --quiet --frames 30 --out " + demo.string(), base / "demo_run").exit_code == 0);
  CHECK(report_keys(demo / "report.json") == schema);
  const AppRun c = run_suremap(
      "correct --quiet --predictions " + wall_predictions().string() + " --out " + correct.string(),
      base / "correct_run");
  INFO("correct stderr: " << c.err);
  REQUIRE(c.exit_code == 0);
  CHECK(report_keys(correct / "report.json") == schema);
  sure::JsonValue v;
  REQUIRE(sure::json_parse(slurp(correct / "report.json"), &v).ok());
  CHECK(v.find("ate_sim3")->is_null());  // no ground truth: the ATE keys are null, not absent
  if (!have_shared("golden/lingbot-tiny-a")) return;
  // The KV flags under their new names (the other tests use the old spellings, kept as aliases).
  const AppRun r =
      run_suremap("run --quiet --model " + tiny_model().string() + " --images " + frames_dir().string() +
                      " --width 224 --scale-frames 2 --kv-window 3 --kv-keyframe-interval 2 "
                      "--threads 2 --out " +
                      run.string(),
                  base / "run_run");
  INFO("run stderr: " << r.err);
  REQUIRE(r.exit_code == 0);
  CHECK(report_keys(run / "report.json") == schema);
}

TEST_CASE("run --gt: image names that are TUM timestamps associate by stamp (within 0.01 s), else refused") {
  if (!have_shared("golden/lingbot-tiny-a")) return;
  const fs::path base = tmp_dir("apps_run_tum"), frames = base / "frames";
  fs::create_directories(frames);
  const fs::path src = shared_dir() / "golden/lingbot-tiny-a/frames";
  std::vector<std::string> stamps;
  for (int k = 0; k < 12; ++k) {
    char name[32];
    std::snprintf(name, sizeof name, "%.6f", 1305031102.175304 + 0.033 * k);
    stamps.push_back(name);
    char from[16];
    std::snprintf(from, sizeof from, "%03d.png", k);
    fs::copy_file(src / from, frames / (stamps.back() + ".png"), fs::copy_options::overwrite_existing);
  }
  // Ground truth a few milliseconds off each image stamp (as a motion-capture clock is), and one 20 ms off.
  const auto gt_text = [&](double offset) {
    std::string t;
    for (int k = 0; k < 12; ++k)
      t += std::to_string(std::stod(stamps[k]) + offset) + " " + std::to_string(0.1 * std::cos(0.3 * k)) +
           " " + std::to_string(0.1 * std::sin(0.3 * k)) + " " + std::to_string(0.02 * k) + " 0 0 0 1\n";
    return t;
  };
  write_text(base / "near.tum", gt_text(0.004));
  write_text(base / "far.tum", gt_text(0.02));
  const std::string cmd = "run --json --quiet --model " + tiny_model().string() + " --images " +
                          frames.string() + kStreamOpts + " --gt ";
  fs::remove_all(base / "near");
  fs::remove_all(base / "far");
  const AppRun ok = run_suremap(cmd + (base / "near.tum").string() + " --out " + (base / "near").string(),
                                base / "near_run");
  INFO("stderr: " << ok.err);
  REQUIRE(ok.exit_code == 0);
  sure::JsonValue v;
  REQUIRE(sure::json_parse(slurp(base / "near/report.json"), &v).ok());
  CHECK(json_number(v, "ate_pairs") == 11);  // every frame but frame 0
  const std::string tum = slurp(base / "near/trajectory.tum");
  CHECK(count_lines(tum) == 12);
  CHECK(tum.rfind("0.000000 ", 0) == 0);  // the output's stamps are frame indices (README, Outputs)
  CHECK(tum.find("\n11.000000 ") != std::string::npos);

  const AppRun far =
      run_suremap(cmd + (base / "far.tum").string() + " --out " + (base / "far").string(), base / "far_run");
  CHECK(far.exit_code == 2);
  CHECK(count_lines(far.err) == 1);
  CHECK(far.err.find("far.tum") != std::string::npos);
  CHECK(!fs::exists(base / "far/report.json"));
}

TEST_CASE(
    "run: a model whose outputs overflow (finite weights, NaN/Inf outputs) stops at the frame, exit 2") {
  if (!have_shared("golden/lingbot-tiny-a/weights.safetensors")) return;
  const fs::path base = tmp_dir("apps_run_overflow");
  const fs::path model = overflow_model(base);
  fs::remove_all(base / "out");
  const AppRun r = run_suremap("run --quiet --model " + model.string() + " --images " +
                                   frames_dir().string() + kStreamOpts + " --out " + (base / "out").string(),
                               base / "run");
  CHECK(r.exit_code == 2);
  CHECK(count_lines(r.err) == 1);
  CHECK(r.err.find("frame 0: the model's") != std::string::npos);
  CHECK(r.err.find("is not finite") != std::string::npos);
  CHECK(r.err.find(model.string()) != std::string::npos);
  CHECK(!fs::exists(base / "out/trajectory.tum"));  // nothing that looks complete
  CHECK(!fs::exists(base / "out/report.json"));
}
