// The files a run writes as it streams (apps/suremap/outputs/stream_files.h): after every checkpoint each
// holds one line per frame; the committed prefix is never written again (so a checkpoint's work is bounded
// by the tail), the tail holds the current poses; Finish writes the corrected trajectory whole.
#include <doctest/doctest.h>

#include <filesystem>
#include <sstream>
#include <string>
#include <vector>

#include "apps/suremap/outputs/stream_files.h"
#include "tests/apps/app_runner.h"
#include "tests/test_support.h"

namespace fs = std::filesystem;
using sure::app::PoseRange;
using sure::app::PoseVisit;
using sure::app::StreamFiles;
using sure::app::TumLine;

namespace {

std::vector<std::string> lines_of(const fs::path& p) {
  std::vector<std::string> out;
  std::istringstream in(sure::test::slurp(p));
  for (std::string l; std::getline(in, l);) out.push_back(l + "\n");
  return out;
}

Eigen::Isometry3d pose(int frame, int version) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.translation() = Eigen::Vector3d(frame, 0.001 * version, -frame);
  return T;
}

}  // namespace

TEST_CASE("stream files: checkpoints keep the committed prefix, write the tail, Finish writes all") {
  const fs::path dir = sure::test::tmp_dir("apps_stream_files") / "out";
  fs::remove_all(dir);
  sure::app::OutputDir out;
  REQUIRE(out.Open(dir.string(), false).ok());
  StreamFiles files(&out);
  constexpr int kEvery = 50, kFrames = 2 * StreamFiles::kMaxTail + 7 * kEvery;
  std::vector<int> version;  // the version of each frame's current corrected pose
  sure::app::FrameStamps stamps;
  const PoseRange full = [&](int from, const PoseVisit& visit) {
    for (int i = from; i < static_cast<int>(version.size()); ++i) visit(i, pose(i, version[i]));
  };
  const PoseRange raw = [&](int from, const PoseVisit& visit) {
    for (int i = from; i < static_cast<int>(version.size()); ++i) visit(i, pose(i, 0));
  };
  std::vector<std::string> before;
  int committed = 0;
  for (int n = kEvery; n <= kFrames; n += kEvery) {
    CAPTURE(n);
    for (int i = static_cast<int>(version.size()); i < n; ++i) {
      version.push_back(0);
      stamps.Add(10 + i + (i >= 700 ? 3 : 0));  // three frames dropped before frame 700
      files.AddFrameLine("{\"frame\":" + std::to_string(i) + "}");
    }
    for (int& v : version) ++v;  // every pose moves (a loop): nothing is settled
    const int settled = n < StreamFiles::kMaxTail ? n / 2 : 0;
    REQUIRE(files.Checkpoint(n, settled, full, raw, stamps).ok());
    const std::vector<std::string> tum = lines_of(dir / "trajectory.tum");
    REQUIRE(tum.size() == static_cast<size_t>(n));
    CHECK(lines_of(dir / "trajectory.kitti").size() == static_cast<size_t>(n));
    CHECK(lines_of(dir / "trajectory_raw.tum").size() == static_cast<size_t>(n));
    CHECK(lines_of(dir / "frames.jsonl").size() == static_cast<size_t>(n));
    // The committed prefix was not written again; the tail after it holds the current poses.
    for (int i = 0; i < committed; ++i) CHECK(tum[i] == before[i]);
    for (int i = committed; i < n; ++i) CHECK(tum[i] == TumLine(stamps[i], pose(i, version[i])));
    // The prefix now ends at the settled frames, or kMaxTail frames before the newest.
    committed = std::max(committed, std::max(settled, n - StreamFiles::kMaxTail));
    before = tum;
  }
  // An old frame kept its early pose until the end: the checkpoints left it alone.
  CHECK(before[0] != TumLine(stamps[0], pose(0, version[0])));
  REQUIRE(files.Finish(kFrames, full, raw, stamps).ok());
  const std::vector<std::string> tum = lines_of(dir / "trajectory.tum");
  const std::vector<std::string> raw_tum = lines_of(dir / "trajectory_raw.tum");
  REQUIRE(tum.size() == static_cast<size_t>(kFrames));
  REQUIRE(raw_tum.size() == static_cast<size_t>(kFrames));
  for (int i = 0; i < kFrames; ++i) {
    CHECK(tum[i] == TumLine(stamps[i], pose(i, version[i])));
    CHECK(raw_tum[i] == TumLine(stamps[i], pose(i, 0)));
  }
  CHECK(lines_of(dir / "trajectory.kitti").size() == static_cast<size_t>(kFrames));
  CHECK_FALSE(sure::test::has_temp_file(dir));
}

TEST_CASE("stream files: frame stamps kept as runs give every position's number") {
  sure::app::FrameStamps stamps;
  for (int number : {0, 1, 2, 5, 6, 9}) stamps.Add(number);
  CHECK(stamps.size() == 6);
  CHECK(stamps.All() == std::vector<double>{0, 1, 2, 5, 6, 9});
  CHECK(stamps[3] == 5);
  CHECK(stamps[6] == 6);  // past the end: the position
  sure::app::FrameStamps steady;
  for (int k = 0; k < 100000; ++k) steady.Add(k + 4);
  CHECK(steady[99999] == 100003);
}
