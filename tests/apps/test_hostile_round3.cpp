// Round 3 of the hostile-input report (../shared/reports/hostile-input-round3.md), its recipes against the
// binaries: flipped model bits caught on the load path, signals stopping every command within a frame, an ATE
// that cannot be computed kept a diagnostic, FIFOs and devices refused where a file is meant, concurrent
// writers into one OUT, frames of mixed sizes, stray arguments, the y4m header details.
#include <doctest/doctest.h>
#include <fcntl.h>
#include <signal.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <string>
#include <thread>
#include <vector>

#include "runtime/format/weights_file.h"
#include "runtime/network/model.h"
#include "surecore/io/image_io.h"
#include "tests/apps/app_runner.h"
#include "tests/apps/predictions_writer.h"
#include "tests/apps/tiny_model.h"
#include "weights_tools/convert.h"

namespace fs = std::filesystem;
using namespace sure::test;
using Clock = std::chrono::steady_clock;

namespace {

fs::path fresh(const std::string& name) {
  const fs::path dir = tmp_dir("apps_round3") / name;
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

// `timeout 10 TOOL ARGS`: a regression that blocks (a FIFO in open()) fails the test instead of hanging it.
AppRun guarded(const std::string& tool, const std::string& args, const fs::path& scratch,
               const std::string& env = "") {
  const auto o = scratch.string() + ".stdout", e = scratch.string() + ".stderr";
  const std::string cmd = env + (env.empty() ? "" : " ") + "timeout 10 " + (bin_dir() / tool).string() + " " +
                          args + " > " + o + " 2> " + e;
  const int st = std::system(cmd.c_str());
  AppRun r;
  r.exit_code = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
  r.out = slurp(o);
  r.err = slurp(e);
  return r;
}

// A temporary file or an OUT.lock left behind.
bool any_tmp(const fs::path& dir) {
  std::error_code ec;
  for (const auto& e : fs::recursive_directory_iterator(dir, ec))
    if (e.path().filename().string().find(".lock") != std::string::npos) return true;
  return has_temp_file(dir);
}

// n frames of 64x48 4:2:0, a gradient moving by frame.
fs::path write_y4m(const fs::path& p, int n, const std::string& header = "YUV4MPEG2 W64 H48 F10:1 C420jpeg") {
  std::string s = header + "\n";
  for (int f = 0; f < n; ++f) {
    s += "FRAME\n";
    for (int i = 0; i < 64 * 48; ++i) s.push_back(static_cast<char>((i % 64) * 3 + 5 * f));
    s.append(2 * 32 * 24, static_cast<char>(128));
  }
  write_text(p, s);
  return p;
}

// A 16-bit grey PNG of w x h.
fs::path write_png(const fs::path& p, int w, int h, int seed) {
  std::vector<uint16_t> px(static_cast<size_t>(w) * h);
  for (size_t i = 0; i < px.size(); ++i) px[i] = static_cast<uint16_t>((i * 977 + seed * 131) % 65536);
  REQUIRE(sure::core::WritePng16(p.string(), px.data(), w, h).ok());
  return p;
}

// Forks TOOL ARGV..., stdout and stderr to files beside `scratch`.
pid_t spawn(const std::string& tool, const std::vector<std::string>& argv, const fs::path& scratch) {
  std::fflush(stdout);  // the child must not write the test's buffered output again
  std::fflush(stderr);
  const pid_t pid = fork();
  if (pid == 0) {
    std::freopen((scratch.string() + ".stdout").c_str(), "w", stdout);
    std::freopen((scratch.string() + ".stderr").c_str(), "w", stderr);
    std::vector<char*> a;
    const std::string bin = (bin_dir() / tool).string();
    a.push_back(const_cast<char*>(bin.c_str()));
    for (const std::string& s : argv) a.push_back(const_cast<char*>(s.c_str()));
    a.push_back(nullptr);
    execv(bin.c_str(), a.data());
    _exit(127);
  }
  return pid;
}

int wait_exit(pid_t pid) {
  int st = 0;
  waitpid(pid, &st, 0);
  return WIFEXITED(st) ? WEXITSTATUS(st) : -WTERMSIG(st);
}

bool wait_for(const fs::path& p, double seconds) {
  for (auto t0 = Clock::now(); std::chrono::duration<double>(Clock::now() - t0).count() < seconds;) {
    if (fs::exists(p)) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  return false;
}

// A predictions folder of n frames (one 32x24 PFM hard-linked), poses from `pose`.
template <class Pose>
fs::path predictions(const std::string& name, int n, Pose pose) {
  const fs::path dir = fresh(name);
  write_text(dir / "meta.json", meta_json(32, 24, 30, 30, 16, 12));
  const fs::path first = dir / "depth" / frame_name(0, ".pfm");
  write_pfm(first, 32, 24, std::vector<float>(32 * 24, 2.0f));
  std::vector<int> idx;
  std::vector<Eigen::Isometry3d> poses;
  for (int k = 0; k < n; ++k) {
    if (k > 0) fs::create_hard_link(first, dir / "depth" / frame_name(k, ".pfm"));
    idx.push_back(k);
    poses.push_back(pose(k));
  }
  write_text(dir / "poses.tum", tum_text(idx, poses));
  return dir;
}

Eigen::Isometry3d at_x(double x) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.translation().x() = x;
  return T;
}

}  // namespace

// The file offset of each tensor's data: the data area ends, 64-byte aligned, at the file's end.
std::vector<size_t> data_offsets(const sure::WeightsFile& wf) {
  const sure::TensorView& last = wf.tensors().back();
  const char* end = static_cast<const char*>(last.data) + last.nbytes();
  const size_t end_off =
      static_cast<size_t>(wf.file_bytes()) - static_cast<size_t>((64 - last.nbytes() % 64) % 64);
  std::vector<size_t> off;
  for (const sure::TensorView& t : wf.tensors())
    off.push_back(end_off - static_cast<size_t>(end - static_cast<const char*>(t.data)));
  return off;
}

TEST_CASE("round 3, defect 1: a bit flipped in any tensor's data stops the load, naming the tensor") {
  if (!have_shared("golden/lingbot-tiny-a")) return;
  const fs::path model = tiny_model(), dir = fresh("flip");
  const std::string bytes = slurp(model);
  sure::WeightsFile wf;
  REQUIRE(sure::WeightsFile::open(model.string(), &wf).ok());
  const std::vector<size_t> off = data_offsets(wf);
  const fs::path flip = dir / "flip.surew";
  write_text(flip, bytes);
  const int fd = ::open(flip.c_str(), O_WRONLY);
  REQUIRE(fd >= 0);
  // One bit in the middle of every 3rd tensor (flipped in place, then back): the network's loaders and its
  // heads check each tensor they read.
  for (size_t i = 0; i < off.size(); i += 3) {
    const sure::TensorView& t = wf.tensors()[i];
    const size_t at = off[i] + static_cast<size_t>(t.nbytes() / 2);
    const char flipped = static_cast<char>(bytes[at] ^ 1);
    REQUIRE(pwrite(fd, &flipped, 1, static_cast<off_t>(at)) == 1);
    std::unique_ptr<sure::Model> m;
    const sure::Status st = sure::Model::open(flip.string(), sure::Precision::fp32, &m);
    CAPTURE(t.name);
    CHECK(st.message().find("tensor " + t.name + ": checksum mismatch") != std::string::npos);
    REQUIRE(pwrite(fd, &bytes[at], 1, static_cast<off_t>(at)) == 1);
  }
  ::close(fd);
  // The three commands that load a model: exit 2, one line naming the file and the tensor, nothing written.
  const sure::TensorView& t = wf.tensors()[off.size() / 2];
  std::string b = bytes;
  b[off[off.size() / 2] + 3] ^= 0x10;
  write_text(flip, b);
  const fs::path clip = write_y4m(dir / "ok3.y4m", 3), frames = fresh("flip_frames");
  write_png(frames / "000.png", 64, 48, 0);
  const std::string bad = "tensor " + t.name + ": checksum mismatch";
  expect_bad_input(guarded("suremap",
                           "run --model " + flip.string() + " --images " + clip.string() + " --out " +
                               (dir / "o").string() + " --width 56 --quiet",
                           dir / "run"),
                   flip.string(), bad);
  CHECK(!fs::exists(dir / "o"));
  expect_bad_input(guarded("suremap",
                           "infer --model " + flip.string() + " --frames " + frames.string() + " --dump " +
                               (dir / "d.safetensors").string() + " --width 56",
                           dir / "infer"),
                   flip.string(), bad);
  CHECK(!fs::exists(dir / "d.safetensors"));
  expect_bad_input(guarded("suremap", "bench model --model " + flip.string() + " --frames 1", dir / "bench"),
                   flip.string(), bad);
}

TEST_CASE("round 3, defects 2 and 8: demo and correct stop within a second on INT, TERM, HUP and QUIT") {
  const fs::path dir = fresh("signals");
  const fs::path pred = predictions("signals_pred", 3000, [](int k) { return at_x(0.05 * k); });
  int n = 0;
  for (const int sig : {SIGINT, SIGTERM, SIGHUP, SIGQUIT}) {
    const bool demo = n++ % 2 == 0;
    const fs::path out = dir / ("o" + std::to_string(sig));
    const std::vector<std::string> argv =
        demo ? std::vector<std::string>{"demo", "--out",   out.string(),  "--frames",
                                        "3000", "--quiet", "--save-depth"}
             : std::vector<std::string>{"correct", "--predictions", pred.string(),
                                        "--out",   out.string(),    "--quiet"};
    const pid_t pid = spawn("suremap", argv, dir / ("s" + std::to_string(sig)));
    REQUIRE(pid > 0);
    CHECK(wait_for(out / "trajectory.tum", 20));  // the first periodic write: frames are streaming
    const auto t0 = Clock::now();
    kill(pid, sig);
    const int rc = wait_exit(pid);
    const double s = std::chrono::duration<double>(Clock::now() - t0).count();
    CAPTURE(sig);
    CAPTURE(demo);
    CHECK(rc == 0);  // a cooperative stop: complete outputs for the frames seen
    CHECK(s < 1.0);
    const std::string report = slurp(out / "report.json");
    CHECK(report.find("\"stopped\":\"signal\"") != std::string::npos);
    CHECK(report.find("\"frames\":3000,") == std::string::npos);
    CHECK(fs::exists(out / "points.ply"));
    CHECK(!any_tmp(out));
  }
}

TEST_CASE("round 3, defect 3: an ATE the alignment cannot compute is null with its reason, outputs kept") {
  const fs::path pred = predictions("static", 12, [](int) { return Eigen::Isometry3d::Identity(); });
  const fs::path dir = fresh("static_out"), out = dir / "o";
  std::string gt;
  for (int i = 0; i < 12; ++i)
    gt += std::to_string(i) + " " + std::to_string(0.05 * i) + " 0 " + std::to_string(0.01 * i * i) +
          " 0 0 0 1\n";
  write_text(dir / "gt.tum", gt);
  const AppRun r = guarded("suremap",
                           "correct --quiet --predictions " + pred.string() + " --out " + out.string() +
                               " --gt " + (dir / "gt.tum").string(),
                           dir / "run");
  CAPTURE(r.err);
  CHECK(r.exit_code == 0);
  CHECK(r.err.find("warning: no ATE against --gt") != std::string::npos);
  CHECK(r.err.find("Sim(3) alignment failed") != std::string::npos);
  for (const char* f : {"trajectory.tum", "trajectory_raw.tum", "points.ply", "report.json", "report.html"})
    CHECK_MESSAGE(fs::exists(out / f), f);
  CHECK(slurp(out / "report.json").find("\"ate_sim3\":null") != std::string::npos);
}

TEST_CASE(
    "round 3, defect 4: FIFOs and devices where a file is meant are refused at once; text inputs capped") {
  const fs::path dir = fresh("fifo"), fifo = dir / "f.X", clip = write_y4m(dir / "ok3.y4m", 3);
  REQUIRE(mkfifo(fifo.c_str(), 0644) == 0);
  const std::string f = fifo.string(), o = (dir / "o").string();
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"suremap", "eval pgo --g2o " + f},
      {"suremap", "eval ate --est " + f + " --ref " + f},
      {"suremap", "eval recon --pred " + f + " --gt " + f},
      {"suremap", "run --quiet --model " + f + " --images " + clip.string() + " --out " + o},
      {"suremap", "bench model --model " + f},
      {"surew", "verify " + f},
      {"surew", "info " + f},
      {"surew", "diff " + f + " " + f},
      {"surew", "convert " + f + " " + (dir / "c.surew").string()},
      {"surew", "random --arch " + f + " " + (dir / "r.surew").string()},
  };
  for (const auto& [tool, args] : cases) {
    CAPTURE(args);
    const auto t0 = Clock::now();
    expect_bad_input(guarded(tool, args, dir / "r"), f, "not a regular file");
    CHECK(std::chrono::duration<double>(Clock::now() - t0).count() < 2.0);
  }
  CHECK(!fs::exists(o));
  expect_bad_input(guarded("suremap", "eval pgo --g2o /dev/zero", dir / "z"), "/dev/zero",
                   "not a regular file");
  // A g2o of 64 MiB + 1 (sparse): refused from its size, never read.
  const fs::path big = dir / "big.g2o";
  { std::ofstream(big) << "VERTEX_SE3:QUAT 0 0 0 0 0 0 0 1\n"; }
  fs::resize_file(big, (uint64_t{1} << 26) + 1);
  double peak = 0;
  const AppRun r = run_tool("suremap", "eval pgo --g2o " + big.string(), dir / "big", &peak);
  expect_bad_input(r, big.string(), "more than");
  CHECK(peak < 100);
}

TEST_CASE("round 3, defect 5: two writers into one OUT: one succeeds, the other is refused, never corrupt") {
  const fs::path dir = fresh("race"), out = dir / "m.surew";
  const std::string arch = (dir / "small.json").string();  // tests/weights/small_arch.h
  write_text(arch,
             R"({"embed_dim":64,"depth":4,"selected_layers":[0,1,2,3],"img_size":28,"dino":{"depth":1},)"
             R"("camera_head":{"trunk_depth":1},"dpt":{"features":8,"out_channels":[8,8,16,16]}})");
  int refused = 0;
  for (int i = 0; i < 20; ++i) {
    const pid_t a = spawn("surew", {"random", "--arch", arch, out.string()}, dir / "a");
    const pid_t b =
        spawn("surew", {"random", "--arch", arch, "--dtype", "q8", "--seed", "2", out.string()}, dir / "b");
    const int ra = wait_exit(a), rb = wait_exit(b);
    CAPTURE(i);
    CHECK((ra == 0 || rb == 0));
    CHECK((ra == 0 || ra == 2));
    CHECK((rb == 0 || rb == 2));
    refused += (ra == 2) + (rb == 2);
    CHECK(guarded("surew", "verify " + out.string(), dir / "v").exit_code == 0);
    CHECK(!any_tmp(dir));
  }
  MESSAGE(refused << " of 20 races refused the second writer");
  // Deterministically: OUT.lock held elsewhere refuses surew; a locked OUT folder refuses demo.
  const int fd = ::open((out.string() + ".lock").c_str(), O_RDWR | O_CREAT, 0644);
  REQUIRE(flock(fd, LOCK_EX) == 0);
  expect_bad_input(guarded("surew", "random --arch " + arch + " " + out.string(), dir / "l"), out.string(),
                   "another run");
  ::close(fd);
  fs::remove(out.string() + ".lock");
  const fs::path folder = dir / "demo";
  fs::create_directories(folder);
  const int dfd = ::open(folder.c_str(), O_RDONLY | O_DIRECTORY);
  REQUIRE(flock(dfd, LOCK_EX) == 0);
  expect_bad_input(guarded("suremap", "demo --quiet --frames 40 --out " + folder.string(), dir / "d"),
                   folder.string(), "another run");
  ::close(dfd);
  CHECK(fs::is_empty(folder));
}

TEST_CASE("round 3, defect 6: mixed frame sizes refused before any output; an undecodable frame removes it") {
  if (!have_shared("golden/lingbot-tiny-a")) return;
  const fs::path model = tiny_model(), dir = fresh("frames");
  for (int k = 0; k < 4; ++k) write_png(dir / (std::to_string(k) + ".png"), 64, 48, k);
  write_png(dir / "small.png", 32, 24, 9);
  write_text(dir / "mixed.txt", "0.png\n1.png\nsmall.png\n");
  const std::string run = "run --quiet --width 56 --scale-frames 2 --kv-window 3 --model " + model.string();
  const fs::path o1 = dir / "o1", o2 = dir / "o2";
  expect_bad_input(
      guarded("suremap", run + " --images " + (dir / "mixed.txt").string() + " --out " + o1.string(),
              dir / "r1"),
      "small.png", "--allow-resize");
  CHECK(!fs::exists(o1));
  const std::string png = slurp(dir / "3.png");
  write_text(dir / "cut.png", png.substr(0, png.size() / 2));
  write_text(dir / "cut.txt", "0.png\n1.png\n2.png\ncut.png\n");
  const AppRun r = guarded(
      "suremap", run + " --images " + (dir / "cut.txt").string() + " --out " + o2.string(), dir / "r2");
  expect_bad_input(r, "cut.png");
  CHECK(count_regular(o2) == 0);
}

TEST_CASE(
    "round 3, defects 9 and 11: stray words, repeated and value-less options; OUT files checked first") {
  const fs::path dir = fresh("args");
  const auto usage = [&](const std::string& args, const std::string& word) {
    const AppRun r = guarded("suremap", args, dir / "u");
    CAPTURE(args);
    CAPTURE(r.err);
    CHECK(r.exit_code == 2);
    CHECK(count_lines(r.err) == 1);
    CHECK(r.err.find(word) != std::string::npos);
  };
  usage("demo -h --out " + (dir / "d").string(), "unexpected argument '-h'");
  usage("demo -out " + (dir / "d").string(), "unexpected argument '-out'");
  usage("demo --frames 40 --frames 50 --out " + (dir / "d").string(), "'--frames' is given more than once");
  usage("demo --out " + (dir / "d").string() + " --frames", "'--frames' needs a value");
  CHECK(!fs::exists(dir / "d"));
  const fs::path tum = dir / "a.tum";
  write_text(tum, "0 0 0 0 0 0 0 1\n1 1 0 0 0 0 0 1\n2 2 1 0 0 0 0 1\n3 0 1 1 0 0 0 1\n");
  usage("eval ate --est " + tum.string() + " --ref " + tum.string() + " junk", "unexpected argument 'junk'");
  const std::string missing = (dir / "no" / "x").string();
  usage("infer --model m.surew --frames . --dump " + missing, "--dump " + missing);
  write_text(dir / "g.g2o",
             "VERTEX_SE3:QUAT 0 0 0 0 0 0 0 1\nVERTEX_SE3:QUAT 1 1 0 0 0 0 0 1\n"
             "EDGE_SE3:QUAT 0 1 1 0 0 0 0 0 1 1 0 0 0 0 0 1 0 0 0 0 1 0 0 0 1 0 0 1 0 1\n");
  usage("eval pgo --g2o " + (dir / "g.g2o").string() + " --out " + missing, "--out " + missing);
  expect_bad_input(guarded("suremap", "bench model --model " + (dir / "none.surew").string(), dir / "b"),
                   "none.surew");
}

TEST_CASE("round 3, defect 7(a): eval ate associates 200k stamps in well under 2 s") {
  const fs::path dir = fresh("ate_big"), tum = dir / "x.tum";
  std::string s;
  for (int i = 0; i < 200000; ++i)
    s += std::to_string(1e6 + 0.033 * i) + " " + std::to_string(std::sin(i * 1e-3)) + " " +
         std::to_string(std::cos(i * 1e-3)) + " " + std::to_string(i * 1e-5) + " 0 0 0 1\n";
  write_text(tum, s);
  const auto t0 = Clock::now();
  const AppRun r = guarded("suremap", "eval ate --est " + tum.string() + " --ref " + tum.string(), dir / "r");
  CAPTURE(r.err);
  CHECK(r.exit_code == 0);
  CHECK(std::chrono::duration<double>(Clock::now() - t0).count() < 2.0);
}

TEST_CASE(
    "round 3, defect 12: a y4m header with a repeated field or a CRLF end is bad input, nothing written") {
  if (!have_shared("golden/lingbot-tiny-a")) return;
  const fs::path model = tiny_model(), dir = fresh("y4m");
  const std::string run = "run --quiet --width 56 --model " + model.string() + " --images ";
  const fs::path dup = write_y4m(dir / "dup.y4m", 3, "YUV4MPEG2 W64 W32 H48 F10:1 C420jpeg");
  expect_bad_input(guarded("suremap", run + dup.string() + " --out " + (dir / "o").string(), dir / "r"),
                   dup.string(), "W twice");
  const fs::path crlf = write_y4m(dir / "crlf.y4m", 3, "YUV4MPEG2 W64 H48 F10:1 C420jpeg\r");
  expect_bad_input(guarded("suremap", run + crlf.string() + " --out " + (dir / "o").string(), dir / "r"),
                   crlf.string(), "CRLF");
  CHECK(!fs::exists(dir / "o"));
}

TEST_CASE("round 3, defect 11: eval pgo on a graph with no free vertex is bad input") {
  const fs::path dir = fresh("pgo_fixed");
  write_text(dir / "one.g2o", "VERTEX_SE3:QUAT 0 0 0 0 0 0 0 1\n");
  expect_bad_input(guarded("suremap", "eval pgo --g2o " + (dir / "one.g2o").string(), dir / "r"), "one.g2o",
                   "no vertex is free");
}

TEST_CASE("round 3, defect 11: a symlink loop among the frames and a too-long OUT component are bad input") {
  if (!have_shared("golden/lingbot-tiny-a")) return;
  const fs::path dir = fresh("fs_errors"), frames = fresh("fs_errors_frames");
  write_png(frames / "000.png", 64, 48, 0);
  fs::create_symlink("loop", frames / "loop");
  const std::string model = tiny_model().string();
  expect_bad_input(guarded("suremap",
                           "run --quiet --model " + model + " --images " + frames.string() + " --out " +
                               (dir / "o").string() + " --width 56",
                           dir / "loop"),
                   (frames / "loop").string());
  CHECK(!fs::exists(dir / "o"));
  const fs::path clip = write_y4m(dir / "ok2.y4m", 2), long_out = dir / std::string(300, 'x') / "o";
  expect_bad_input(guarded("suremap",
                           "run --quiet --model " + model + " --images " + clip.string() + " --out " +
                               long_out.string() + " --width 56",
                           dir / "long"),
                   std::string(300, 'x'));
  CHECK(count_regular(dir) == 1 + 4);  // the clip and the two runs' captured stdout/stderr
}

TEST_CASE("round 3, defect 11: infer with weights whose outputs are not finite is bad input (exit 2)") {
  if (!have_shared("golden/lingbot-tiny-a/weights.safetensors")) return;
  const fs::path dir = fresh("infer_nan"), frames = fresh("infer_nan_frames");
  const fs::path model = overflow_model(dir);
  write_png(frames / "000.png", 64, 48, 0);
  expect_bad_input(guarded("suremap",
                           "infer --model " + model.string() + " --frames " + frames.string() + " --dump " +
                               (dir / "d.safetensors").string() + " --width 56",
                           dir / "infer"),
                   model.string(), "is not finite");
  CHECK(!fs::exists(dir / "d.safetensors"));
}

TEST_CASE("round 3, defects 9 and 12: a y4m without frames is named; --threads states its range") {
  if (!have_shared("golden/lingbot-tiny-a")) return;
  const fs::path dir = fresh("no_frames"), clip = write_y4m(dir / "empty.y4m", 0);
  const std::string model = tiny_model().string();
  expect_bad_input(guarded("suremap",
                           "run --quiet --model " + model + " --images " + clip.string() + " --out " +
                               (dir / "o").string() + " --width 56",
                           dir / "run"),
                   clip.string(), "no frame after the header");
  CHECK(!fs::exists(dir / "o"));
  const AppRun t = guarded("suremap",
                           "run --quiet --model " + model + " --images " + clip.string() + " --out " +
                               (dir / "o").string() + " --threads 100000",
                           dir / "threads");
  CHECK(t.exit_code == 2);
  CHECK(t.err.find("[1, 1024]") != std::string::npos);
}

TEST_CASE("round 3, defect 15: an unknown SURE_ISA stops the command, as a bad SURE_TUNING does") {
  const fs::path dir = fresh("isa");
  const AppRun r = guarded("suremap", "eval ate --est x --ref x", dir / "r", "SURE_ISA=avx3");
  CAPTURE(r.err);
  CHECK(r.exit_code == 2);
  CHECK(count_lines(r.err) == 1);
  CHECK(r.err.find("SURE_ISA=avx3: unknown level") != std::string::npos);
}

TEST_CASE("round 3, defect 15: unknown SURE_KERNELS names stop the command; known ones of any table run") {
  const fs::path dir = fresh("kernels_env"), tum = dir / "a.tum";
  write_text(tum, "0 0 0 0 0 0 0 1\n1 1 0 0 0 0 0 1\n2 2 1 0 0 0 0 1\n3 0 1 1 0 0 0 1\n");
  const std::string ate = "eval ate --est " + tum.string() + " --ref " + tum.string();
  const AppRun r = guarded("suremap", ate, dir / "r", "SURE_KERNELS=u32_crc32__scalar,f32_gemm_typo");
  CAPTURE(r.err);
  CHECK(r.exit_code == 2);
  CHECK(count_lines(r.err) == 1);
  CHECK(r.err.find("no variant 'f32_gemm_typo' in this build") != std::string::npos);
  const std::string known =
      "SURE_KERNELS=u32_crc32__scalar,,f64_subtract_abt_3x3__scalar,u16_hamming256_matrix__scalar";
  CHECK(guarded("suremap", ate, dir / "k", known).exit_code == 0);
  CHECK(
      guarded("surew", "info " + (dir / "none.surew").string(), dir / "w", known).err.find("SURE_KERNELS") ==
      std::string::npos);
}

TEST_CASE(
    "round 3, defect 15: a predictions folder that is ambiguous or partial is refused, naming the file") {
  const auto run = [](const fs::path& pred, const std::string& name) {
    const fs::path out = fresh(name + "_out") / "o";
    const AppRun r =
        guarded("suremap", "correct --quiet --predictions " + pred.string() + " --out " + out.string(),
                out.parent_path() / "r");
    CHECK(!fs::exists(out));
    return r;
  };
  const auto walk = [](int k) { return at_x(0.05 * k); };
  fs::path p = predictions("both_depths", 6, walk);
  write_png(p / "depth" / frame_name(3, ".png"), 32, 24, 1);
  expect_bad_input(run(p, "both_depths"), (p / "depth" / frame_name(3, ".pfm")).string(),
                   "which one is meant");
  p = predictions("both_images", 6, walk);
  fs::create_directories(p / "images");
  for (int k = 0; k < 6; ++k) write_png(p / "images" / frame_name(k, ".png"), 32, 24, k);
  fs::copy_file(p / "images" / frame_name(2, ".png"), p / "images" / frame_name(2, ".jpg"));
  expect_bad_input(run(p, "both_images"), (p / "images" / frame_name(2, ".jpg")).string(), "both");
  p = predictions("short_intrinsics", 12, walk);
  std::string intr;
  for (int k = 0; k < 5; ++k) intr += std::to_string(k) + " 30 30 16 12\n";
  write_text(p / "intrinsics.txt", intr);
  expect_bad_input(run(p, "short_intrinsics"), (p / "intrinsics.txt").string(), "no line for frame 5");
  write_text(p / "intrinsics.txt", intr + intr);
  expect_bad_input(run(p, "short_intrinsics"), (p / "intrinsics.txt").string() + ":6",
                   "a second line for frame 0");
  write_text(p / "intrinsics.txt", intr + "99 30 30 16 12\n");
  expect_bad_input(run(p, "short_intrinsics"), (p / "intrinsics.txt").string() + ":6", "not in poses.tum");
  write_text(p / "intrinsics.txt", "1e300 30 30 16 12\n");
  expect_bad_input(run(p, "short_intrinsics"), (p / "intrinsics.txt").string() + ":1", "index fx fy cx cy");
  fs::remove(p / "intrinsics.txt");
  REQUIRE(mkfifo((p / "intrinsics.txt").c_str(), 0644) == 0);
  expect_bad_input(run(p, "short_intrinsics"), (p / "intrinsics.txt").string(), "not a regular file");
  fs::remove(p / "intrinsics.txt");
  // A focal length of 1e-300 px: rays of 1e301, a PLY of inf.
  const auto meta = [](const char* fx, const char* cy) {
    return std::string(R"({"width": 32, "height": 24, "fx": )") + fx + R"(, "fy": 30, "cx": 16, "cy": )" +
           cy + "}";
  };
  write_text(p / "meta.json", meta("1e-300", "12"));
  expect_bad_input(run(p, "short_intrinsics"), (p / "meta.json").string(), "[0.01, 1e7] px");
  write_text(p / "meta.json", meta("30", "1e300"));
  expect_bad_input(run(p, "short_intrinsics"), (p / "meta.json").string(), "1e6 px");
}

TEST_CASE("round 3, defect 10: poses of 1e200 m are refused by correct and eval ate, nothing written") {
  const fs::path pred = predictions("far", 12, [](int k) { return at_x(0.05 * k); });
  std::string far_tum;
  for (int k = 0; k < 12; ++k) far_tum += std::to_string(k) + (k < 6 ? " 0.1" : " 1e200") + " 0 0 0 0 0 1\n";
  write_text(pred / "poses.tum", far_tum);
  const fs::path dir = fresh("far_out"), out = dir / "o";
  expect_bad_input(
      guarded("suremap", "correct --quiet --predictions " + pred.string() + " --out " + out.string(),
              dir / "r"),
      (pred / "poses.tum").string() + ":7", "beyond 1e+08 m");
  CHECK(!fs::exists(out));
  write_text(dir / "far.tum", slurp(pred / "poses.tum"));
  const std::string far = (dir / "far.tum").string();
  expect_bad_input(guarded("suremap", "eval ate --est " + far + " --ref " + far, dir / "a"), far, "beyond");
  // Just inside the limit: finite figures.
  std::string edge;
  for (int k = 0; k < 12; ++k)
    edge += std::to_string(k) + " " + std::to_string(9e5 - 1e4 * k) + " " + std::to_string(k * k) + " " +
            std::to_string(k % 3) + " 0 0 0 1\n";
  write_text(dir / "edge.tum", edge);
  const std::string e = (dir / "edge.tum").string();
  const AppRun r = guarded("suremap", "eval ate --json --est " + e + " --ref " + e, dir / "e");
  CAPTURE(r.err);
  CHECK(r.exit_code == 0);
  CHECK(r.out.find("inf") == std::string::npos);
  CHECK(r.out.find("nan") == std::string::npos);
}

TEST_CASE("round 3, defect 15: a NUL in a list line and an empty or repeated --full-window are refused") {
  const fs::path dir = fresh("nul_list");
  write_png(dir / "0.png", 64, 48, 0);
  write_text(dir / "list.txt", std::string("0.png\n0.png") + '\0' + ".jpg\n");
  expect_bad_input(guarded("suremap",
                           "run --quiet --model " + (dir / "m.surew").string() + " --images " +
                               (dir / "list.txt").string() + " --out " + (dir / "o").string(),
                           dir / "r"),
                   (dir / "list.txt").string() + ":2", "a NUL byte");
  CHECK(!fs::exists(dir / "o"));
  const std::string infer = "infer --model m.surew --frames " + dir.string() + " --dump " +
                            (dir / "d.safetensors").string() + " --full-window ";
  for (const char* w : {"\"\"", "1,1", "0,2,0", "1,"}) {
    const AppRun r = guarded("suremap", infer + w, dir / "w");
    CAPTURE(w);
    CHECK(r.exit_code == 2);
    CHECK(r.err.find("--full-window takes distinct") != std::string::npos);
  }
  const std::string none = (dir / "none").string();
  const AppRun r = guarded(
      "suremap", "infer --model m.surew --frames " + none + " --dump " + (dir / "d.safetensors").string(),
      dir / "f");
  expect_bad_input(r, none, "neither a folder");
  CHECK(r.err.find("--images") == std::string::npos);
}

TEST_CASE("round 3, defect 16: demo reuses its own interrupted folder, never another's") {
  const fs::path dir = fresh("demo_reuse"), d = dir / "D";
  const std::string demo = "demo --quiet --no-map --frames 30 --out " + d.string();
  REQUIRE(guarded("suremap", demo, dir / "first").exit_code == 0);
  // What a kill after the first checkpoint leaves: the stream files only (and a temp file).
  for (const char* f : {"report.json", "report.html", "trajectory_gt.tum"}) fs::remove(d / f);
  write_text(d / "trajectory.tum.tmp.99999", "");
  const AppRun again = guarded("suremap", demo, dir / "again");
  CAPTURE(again.err);
  CHECK(again.exit_code == 0);
  CHECK(fs::exists(d / "report.json"));
  CHECK(!fs::exists(d / "trajectory.tum.tmp.99999"));
  // An interrupted run's folder (its raw trajectory starts at the origin), or one with a file of the user's.
  for (const char* f : {"report.json", "report.html", "trajectory_gt.tum"}) fs::remove(d / f);
  const std::string raw = slurp(d / "trajectory_raw.tum");
  write_text(d / "trajectory_raw.tum", "0.000000 0 0 0 0 0 0 1\n" + raw.substr(raw.find('\n') + 1));
  expect_bad_input(guarded("suremap", demo, dir / "run"), d.string(), "not empty");
  write_text(d / "trajectory_raw.tum", raw);
  write_text(d / "notes.txt", "mine");
  expect_bad_input(guarded("suremap", demo, dir / "user"), d.string(), "not empty");
  CHECK(slurp(d / "notes.txt") == "mine");
}

TEST_CASE("round 3, defect 14: a file-size limit hit by correct's map is called a full disk, OUT emptied") {
  const fs::path pred = predictions("spill_full", 200, [](int k) { return at_x(0.05 * k); });
  const fs::path dir = fresh("spill_full_out"), out = dir / "o";
  // 48 blocks (24 or 48 KiB by the shell's unit): the trajectories fit, the map's spill file does not.
  const AppRun r =
      guarded("suremap", "correct --quiet --predictions " + pred.string() + " --out " + out.string(),
              dir / "r", "trap '' XFSZ; ulimit -f 48;");
  CAPTURE(r.err);
  CHECK(r.exit_code == 1);
  CHECK(count_lines(r.err) == 1);
  CHECK(r.err.find("cannot write the map's spill file (disk full?)") != std::string::npos);
  CHECK(count_regular(out) == 0);
}

TEST_CASE("round 3, beyond the report: a constant far depth map (100 km) makes a report, not a crash") {
  // The thumbnail's colour range of a constant map was lo + 1 mm, which a float at 1e5 m cannot hold: a
  // 0/0 colour index.
  const fs::path pred = predictions("far_depth", 12, [](int k) { return at_x(0.05 * k); });
  write_pfm(pred / "depth" / frame_name(0, ".pfm"), 32, 24, std::vector<float>(32 * 24, 1e5f));
  const fs::path dir = fresh("far_depth_out"), out = dir / "o";
  const AppRun r = guarded(
      "suremap", "correct --quiet --predictions " + pred.string() + " --out " + out.string(), dir / "r");
  CAPTURE(r.err);
  CHECK(r.exit_code == 0);
  CHECK(fs::exists(out / "report.html"));
}
