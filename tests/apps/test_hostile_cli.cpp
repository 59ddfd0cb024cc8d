// Issue 16's reproducers against the command line, each input built here: exit codes as the README says,
// --version and group --help, one line naming the file; declared sizes checked before allocation (depth-map
// and PLY bombs: bounded memory and time); TUM lines never cut; a ground truth that matches no frame refused
// before the work; --overwrite removing what the command owns; no NAME.tmp.PID left by a signal.
#include <doctest/doctest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <thread>

#include "surecore/io/image_io.h"
#include "tests/apps/app_runner.h"
#include "tests/apps/predictions_writer.h"

namespace fs = std::filesystem;
using namespace sure::test;

namespace {

// The wall predictions of predictions_writer.h with `n` frames at translations x0 + 0.02 k.
fs::path wall(const std::string& name, int n, double x0 = 0.0) {
  const fs::path dir = tmp_dir("apps_hostile") / name;
  fs::remove_all(dir);
  const int w = 32, h = 24;
  write_text(dir / "meta.json", meta_json(w, h, 30, 30, 16, 12));
  std::vector<int> idx;
  std::vector<Eigen::Isometry3d> poses;
  for (int k = 0; k < n; ++k) {
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.translation() = Eigen::Vector3d(x0 + 0.02 * k, 0, 0);
    idx.push_back(k);
    poses.push_back(T);
    write_pfm(dir / "depth" / frame_name(k, ".pfm"), w, h, std::vector<float>(w * h, 2.0f + 0.01f * (k % 3)));
  }
  write_text(dir / "poses.tum", tum_text(idx, poses));
  return dir;
}

}  // namespace

TEST_CASE("exit codes: bare command 2, --version and group --help 0, malformed input 2 naming the file") {
  const fs::path s = tmp_dir("apps_hostile") / "codes";
  CHECK(run_suremap("", s).exit_code == 2);
  CHECK(run_tool("surew", "", s).exit_code == 2);
  const AppRun v = run_suremap("--version", s);
  CHECK(v.exit_code == 0);
  CHECK(v.out.rfind("suremap ", 0) == 0);
  for (const char* group : {"eval --help", "bench --help"}) {
    const AppRun h = run_suremap(group, s);
    CAPTURE(group);
    CHECK(h.exit_code == 0);
    CHECK(h.out.find("usage: suremap") != std::string::npos);
  }
  CHECK(run_suremap("eval nothing", s).exit_code == 2);

  const fs::path junk = tmp_dir("apps_hostile") / "junk.surew";
  write_text(junk, "not a weights file at all, but long enough for a header ........................");
  for (const char* cmd : {"info", "verify"})
    expect_bad_input(run_tool("surew", std::string(cmd) + " " + junk.string(), s), junk.string());
  expect_bad_input(run_tool("surew", "diff " + junk.string() + " " + junk.string(), s), junk.string());
  expect_bad_input(
      run_tool("surew", "convert " + junk.string() + " " + (tmp_dir("apps_hostile") / "o.surew").string(), s),
      junk.string());
  // surew convert into a folder: refused before reading anything.
  expect_bad_input(run_tool("surew", "convert " + junk.string() + " " + tmp_dir("apps_hostile").string(), s),
                   tmp_dir("apps_hostile").string(), "is a folder");

  // infer lists frames as run does: a folder holding only a README has no images (before the model).
  const fs::path frames = tmp_dir("apps_hostile/readme_only");
  write_text(frames / "README.txt", "not an image\n");
  expect_bad_input(run_suremap("infer --model " + junk.string() + " --frames " + frames.string() +
                                   " --dump " + (tmp_dir("apps_hostile") / "d.safetensors").string(),
                               s),
                   frames.string(), "no .jpg/.jpeg/.png");
  expect_bad_input(
      run_suremap(
          "infer --model " + junk.string() + " --frames " + frames.string() + " --dump x --max-pixels 0", s),
      "--max-pixels");

  // eval: a one-pose trajectory and a PLY without vertices.
  const fs::path one = tmp_dir("apps_hostile") / "one.tum";
  write_text(one, "0 0 0 0 0 0 0 1\n");
  expect_bad_input(run_suremap("eval ate --est " + one.string() + " --ref " + one.string(), s), one.string());
  const fs::path empty = tmp_dir("apps_hostile") / "empty.ply";
  write_text(empty,
             "ply\nformat ascii 1.0\nelement vertex 0\nproperty float x\nproperty float y\n"
             "property float z\nend_header\n");
  expect_bad_input(run_suremap("eval recon --pred " + empty.string() + " --gt " + empty.string(), s),
                   empty.string(), "no vertices");
}

TEST_CASE("bombs: a PLY declaring 2e8 vertices and a 20000x20000 depth PNG cost nothing before the error") {
  const fs::path s = tmp_dir("apps_hostile") / "bombs";
  const fs::path ply = tmp_dir("apps_hostile") / "bomb.ply";
  write_text(ply,
             "ply\nformat binary_little_endian 1.0\nelement vertex 200000000\nproperty float x\n"
             "property float y\nproperty float z\nend_header\n" +
                 std::string(24000, '\0'));
  const auto t0 = std::chrono::steady_clock::now();
  double ply_mib = 0, png_mib = 0;
  expect_bad_input(
      run_tool("suremap", "eval recon --pred " + ply.string() + " --gt " + ply.string(), s, &ply_mib),
      ply.string(), "truncated");

  // A valid 16-bit PNG whose IHDR then says 20000 x 20000 (stb does not check chunk CRCs).
  const fs::path dir = wall("png_bomb", 6);
  std::string png = sure::core::EncodePng16(std::vector<uint16_t>(32 * 24, 2000).data(), 32, 24);
  for (int k = 0; k < 2; ++k)
    for (int b = 0; b < 4; ++b) png[16 + 4 * k + b] = static_cast<char>((20000u >> (8 * (3 - b))) & 0xFF);
  fs::remove(dir / "depth" / frame_name(2, ".pfm"));
  write_text(dir / "depth" / frame_name(2, ".png"), png);
  const fs::path out = tmp_dir("apps_hostile") / "png_bomb_out";
  fs::remove_all(out);
  expect_bad_input(
      run_tool("suremap", "correct --quiet --predictions " + dir.string() + " --out " + out.string(), s,
               &png_mib),
      frame_name(2, ".png"), "20000x20000");
  CHECK(count_regular(out) == 0);
  CHECK(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() < 2.0);
  MESSAGE("peak RSS: PLY bomb " << ply_mib << " MiB, PNG bomb " << png_mib << " MiB");
  CHECK(ply_mib < 200);  // it cost 590 MB before the size check
  CHECK(png_mib < 200);  // ... and 1 GB
}

TEST_CASE("TUM output: poses 1e6 m away keep one line each; eval ate reads our own file") {
  const fs::path s = tmp_dir("apps_hostile") / "tum";
  const fs::path out = tmp_dir("apps_hostile") / "far_out";
  fs::remove_all(out);
  const fs::path beyond = wall("farther", 12, 1e60);  // beyond the limit (trajectory_io.h): refused
  expect_bad_input(
      run_suremap("correct --quiet --no-map --predictions " + beyond.string() + " --out " + out.string(), s),
      (beyond / "poses.tum").string(), "beyond");
  CHECK(!fs::exists(out));
  const fs::path dir = wall("far", 12, -1e6);
  const AppRun r =
      run_suremap("correct --quiet --no-map --predictions " + dir.string() + " --out " + out.string(), s);
  CAPTURE(r.err);
  REQUIRE(r.exit_code == 0);
  const std::string raw = slurp(out / "trajectory_raw.tum");
  CHECK(count_lines(raw) == 12);
  std::istringstream in(raw);
  for (std::string line; std::getline(in, line);) {
    std::istringstream ls(line);
    int fields = 0;
    for (std::string f; ls >> f;) ++fields;
    CHECK(fields == 8);
  }
  const AppRun e = run_suremap("eval ate --align none --est " + (out / "trajectory_raw.tum").string() +
                                   " --ref " + (dir / "poses.tum").string(),
                               s);
  CAPTURE(e.err);
  CHECK(e.exit_code == 0);
}

TEST_CASE("correct --gt whose stamps match no frame: refused before any output") {
  const fs::path s = tmp_dir("apps_hostile") / "gt";
  const fs::path dir = wall("gt_wall", 8);
  const fs::path gt = tmp_dir("apps_hostile") / "gt_real_stamps.tum";
  std::string text;
  for (int k = 0; k < 8; ++k) text += std::to_string(1305031102.175304 + 0.033 * k) + " 0 0 0 0 0 0 1\n";
  write_text(gt, text);
  const fs::path out = tmp_dir("apps_hostile") / "gt_out";
  fs::remove_all(out);
  expect_bad_input(run_suremap("correct --quiet --predictions " + dir.string() + " --gt " + gt.string() +
                                   " --out " + out.string(),
                               s),
                   gt.string(), "match");
  CHECK(!fs::exists(out));
}

TEST_CASE("--overwrite removes what the command owns: no stale depth maps or points.ply survive") {
  const fs::path s = tmp_dir("apps_hostile") / "overwrite";
  const fs::path out = tmp_dir("apps_hostile") / "ow_out";
  fs::remove_all(out);
  REQUIRE(run_suremap("correct --quiet --save-depth --predictions " + wall("ow8", 8).string() + " --out " +
                          out.string(),
                      s)
              .exit_code == 0);
  REQUIRE(fs::exists(out / "points.ply"));
  REQUIRE(fs::exists(out / "depth" / frame_name(7, ".png")));
  write_text(out / "notes.txt", "the user's own file\n");
  const AppRun r = run_suremap("correct --quiet --overwrite --no-map --save-depth --predictions " +
                                   wall("ow4", 4).string() + " --out " + out.string(),
                               s);
  CAPTURE(r.err);
  REQUIRE(r.exit_code == 0);
  CHECK(!fs::exists(out / "points.ply"));
  CHECK(!fs::exists(out / "depth" / frame_name(7, ".png")));
  CHECK(fs::exists(out / "depth" / frame_name(3, ".png")));
  CHECK(fs::exists(out / "notes.txt"));  // not ours: kept
  CHECK(count_lines(slurp(out / "trajectory.tum")) == 4);
}

TEST_CASE("signals: SIGTERM during surew random leaves no OUT.tmp.PID and exits 128 + 15") {
  const fs::path dir = tmp_dir("apps_hostile") / "signal";
  fs::remove_all(dir);
  fs::create_directories(dir);
  const fs::path out = dir / "o.surew";
  const pid_t pid = fork();
  REQUIRE(pid >= 0);
  if (pid == 0) {
    const std::string bin = (bin_dir() / "surew").string();
    std::freopen("/dev/null", "w", stdout);
    execl(bin.c_str(), bin.c_str(), "random", out.c_str(), static_cast<char*>(nullptr));
    _exit(127);
  }
  const fs::path tmp = out.string() + ".tmp." + std::to_string(pid);  // the writer's NAME.tmp.PID
  for (int i = 0; i < 400 && !fs::exists(tmp); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(5));
  CHECK(fs::exists(tmp));
  kill(pid, SIGTERM);
  int status = 0;
  waitpid(pid, &status, 0);
  CHECK(WIFEXITED(status));
  CHECK(WEXITSTATUS(status) == 128 + SIGTERM);
  CHECK(!fs::exists(tmp));
  CHECK(!fs::exists(out));
  CHECK(!has_temp_file(dir));
}

TEST_CASE("progress on a 40-column terminal: each redraw stays on its row (no line added per redraw)") {
  if (std::system("command -v script > /dev/null 2>&1") != 0) {
    MESSAGE("SKIP: util-linux script (a pseudo-terminal) not found");
    return;
  }
  const fs::path dir = tmp_dir("apps_hostile") / "narrow", log = dir / "tty.log";
  fs::remove_all(dir);
  fs::create_directories(dir);
  const std::string inner = "stty cols 40 rows 24; " + (bin_dir() / "suremap").string() +
                            " demo --frames 240 --out " + (dir / "out").string();
  REQUIRE(std::system(("script -qec '" + inner + "' /dev/null > " + log.string() + " 2>&1").c_str()) == 0);
  // What the terminal received: rows end with "\n", a redraw starts with "\r\033[K".
  std::istringstream rows(slurp(log));
  int redraws = 0, rows_with_progress = 0;
  for (std::string row; std::getline(rows, row);) {
    if (row.find("\033[K") == std::string::npos) continue;
    ++rows_with_progress;
    for (size_t p = row.find("\r\033[K"); p != std::string::npos; p = row.find("\r\033[K", p + 1)) {
      const size_t begin = p + 4, end = std::min(row.find('\r', begin), row.size());
      CAPTURE(row.substr(begin, end - begin));
      CHECK(end - begin <= 39);  // one column short of the width: the cursor never wraps
      ++redraws;
    }
  }
  CHECK(rows_with_progress == 1);  // every redraw of the one progress row, then its final "\n"
  CHECK(redraws >= 2);
}
