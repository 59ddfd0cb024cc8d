// The corrector's spill (Corrector::SpillSettled): on a long synthetic stream with late windows, the memory
// it holds is flat after warm-up and every stage's poses are those of the resident corrector bit for bit; a
// window that would move spilled frames is rejected; a failed write keeps the frames resident and says so.
#include <doctest/doctest.h>
#include <malloc.h>
#include <sys/resource.h>

#include <cmath>
#include <csignal>
#include <cstdint>
#include <deque>
#include <random>
#include <string>
#include <vector>

#include "surecore/corrector.h"
#include "tests/surecore/synthetic_room.h"

using namespace sure::core;
using sure::test::MakePose;
using sure::test::Room;

namespace {
const Pinhole kK{20.0, 20.0, 11.5, 8.5};
constexpr int kW = 24, kH = 18;
constexpr int kPeriod = 500;      // the camera's orbit repeats every kPeriod frames
constexpr int kLatency = 12;      // a window is answered this many frames after its request
constexpr double kWindowG = 2.0;  // window world = truth × 2 (translations and depths)

constexpr Stage kStages[] = {Stage::raw, Stage::gn, Stage::scale, Stage::full};

// An orbit in the room, one depth map per orbit position; the raw stream drifts in scale and is noisy.
struct Orbit {
  std::vector<Eigen::Isometry3d> truth;
  std::vector<std::vector<float>> depth;
  Orbit() {
    const Room room;
    for (int i = 0; i < kPeriod; ++i) {
      const double th = 2 * M_PI * i / kPeriod;
      truth.push_back(MakePose({-0.3, 0.5 + 0.3 * std::sin(th), 0.02},
                               {0.6 * std::cos(th) - 0.6, 0.1 * std::sin(2 * th), 0.6 * std::sin(th)}));
      depth.push_back(room.Render(truth.back(), kK, kW, kH));
    }
  }
  const Eigen::Isometry3d& Truth(int i) const { return truth[i % kPeriod]; }
  DepthMap Depth(int i) const { return {depth[i % kPeriod].data(), kW, kH, kW}; }
};

struct Window {
  int due;
  std::vector<int> ids;
};

WindowReport Answer(const Orbit& o, const std::vector<int>& ids, Corrector* c) {
  WindowInput w;
  std::vector<std::vector<float>> d;
  for (int id : ids) {
    Eigen::Isometry3d T = o.Truth(id);
    T.translation() *= kWindowG;
    w.frame_ids.push_back(id);
    w.world_T_cam.push_back(T);
    d.push_back(o.depth[id % kPeriod]);
    for (float& z : d.back()) z *= static_cast<float>(kWindowG);
  }
  for (size_t k = 0; k < ids.size(); ++k) {
    w.depth.push_back({d[k].data(), kW, kH, kW});
    w.stream_depth.push_back(o.Depth(ids[k]));
  }
  return c->AddWindow(w);
}

// Feeds frames [0, n) and answers each window request kLatency frames later; `at(i)` after frame i.
template <class At>
int Stream(const Orbit& o, int n, Corrector* c, At at) {
  std::mt19937 rng(7);
  std::normal_distribution<double> n01(0, 1);
  std::deque<Window> pending;
  Eigen::Isometry3d raw = o.Truth(0);
  int accepted = 0;
  for (int i = 0; i < n; ++i) {
    if (i > 0) {
      Eigen::Isometry3d e = o.Truth(i - 1).inverse() * o.Truth(i);
      const double drift = 1.0 + 0.3 * std::sin(i / 900.0);
      e.translation() = drift * e.translation() + 2e-4 * Eigen::Vector3d(n01(rng), n01(rng), n01(rng));
      raw = raw * e;
    }
    const FrameReport r = c->AddFrame({raw, kK, o.Depth(i), {}});
    if (r.keyframe.window_due) pending.push_back({i + kLatency, r.keyframe.window});
    while (!pending.empty() && pending.front().due <= i) {
      accepted += Answer(o, pending.front().ids, c).accepted;
      pending.pop_front();
    }
    at(i);
  }
  return accepted;
}

std::vector<Eigen::Isometry3d> Poses(const Corrector& c, Stage s, int from = 0) {
  std::vector<Eigen::Isometry3d> out;
  c.ForEachPose(s, from, [&](int, const Eigen::Isometry3d& T) { out.push_back(T); });
  return out;
}

// A hash of stage-s poses' bits (FNV-1a), read without holding them.
uint64_t PoseHash(const Corrector& c, Stage s) {
  uint64_t h = 1469598103934665603ull;
  c.ForEachPose(s, 0, [&](int, const Eigen::Isometry3d& T) {
    const auto* b = reinterpret_cast<const unsigned char*>(T.data());
    for (size_t k = 0; k < sizeof(double) * 16; ++k) h = (h ^ b[k]) * 1099511628211ull;
  });
  return h;
}

// Poses compared bit for bit; the number of frames that differ.
int Differing(const std::vector<Eigen::Isometry3d>& a, const std::vector<Eigen::Isometry3d>& b) {
  int bad = a.size() == b.size() ? 0 : 1 << 30;
  for (size_t i = 0; i < std::min(a.size(), b.size()); ++i) bad += a[i].matrix() != b[i].matrix();
  return bad;
}

Config SpillConfig() {
  Config cfg;
  cfg.keyframes.window_every = 10;  // a window every 50 frames
  return cfg;
}
}  // namespace

TEST_CASE("corrector spill: flat memory over a long stream, every stage bit for bit the resident one's") {
  const Orbit orbit;
  const int n = 20000, mid = n / 2;
  std::vector<std::vector<Eigen::Isometry3d>> spilled(4), resident(4);
  uint64_t spilled_mid = 0, resident_mid = 1;
  {
    Corrector c(SpillConfig());
    c.SpillSettled("");
    size_t heap_warm = 0, heap_max = 0, bytes_warm = 0, bytes_max = 0;
    int tail_max = 0;
    const int accepted = Stream(orbit, n, &c, [&](int i) {
      if (i < 2000) return;
      const size_t heap = mallinfo2().uordblks;
      if (i == 2000) heap_warm = heap, bytes_warm = c.chain_bytes();
      heap_max = std::max(heap_max, heap);
      bytes_max = std::max(bytes_max, c.chain_bytes());
      tail_max = std::max(tail_max, c.resident_frames());
      if (i == mid) spilled_mid = PoseHash(c, Stage::full);
    });
    CHECK(accepted > n / 60);  // nearly every window (one per 50 frames) placed an anchor
    REQUIRE(c.spill_status().ok());
    CHECK(c.spilled_frames() > n - 200);
    CAPTURE(tail_max);
    CHECK(tail_max < 200);  // the unsettled tail: a window's span, the latency and a batch
    CHECK(bytes_max == bytes_warm);
    CAPTURE(heap_warm);
    CAPTURE(heap_max);
    CHECK(heap_max < heap_warm + 16 * 1024);  // a resident chain grows by 256 B a frame: 4.5 MB here
    CHECK(c.anchors().size() < 8);
    for (int s = 0; s < 4; ++s) spilled[s] = Poses(c, kStages[s]);
    // A checkpoint's read from a recent frame: the tail only, and the same poses.
    const std::vector<Eigen::Isometry3d> tail = Poses(c, Stage::full, n - 100);
    CHECK(Differing(tail, {spilled[3].end() - 100, spilled[3].end()}) == 0);

    // A late window whose anchor (frame 147.5) comes before the spilled frames' last anchor is rejected.
    std::vector<int> early;
    for (int id = 100; id <= 195; id += 5) early.push_back(id);
    const WindowReport late = Answer(orbit, early, &c);
    CHECK_FALSE(late.accepted);
    CHECK(std::string(late.reason) == "the window's anchor would move frames already spilled");
    CHECK(Differing(Poses(c, Stage::full), spilled[3]) == 0);
  }
  {
    Corrector c(SpillConfig());
    Stream(orbit, n, &c, [&](int i) {
      if (i == mid) resident_mid = PoseHash(c, Stage::full);
    });
    CHECK(c.spilled_frames() == 0);
    CHECK(c.resident_frames() == n);
    for (int s = 0; s < 4; ++s) resident[s] = Poses(c, kStages[s]);
    CHECK(c.SettledFrames() > n - 200);
  }
  CHECK(spilled_mid == resident_mid);  // mid-stream, the file read while frames were still appended
  for (int s = 0; s < 4; ++s) {
    CAPTURE(s);
    REQUIRE(spilled[s].size() == static_cast<size_t>(n));
    CHECK(Differing(spilled[s], resident[s]) == 0);
  }
  // The stages differ from each other: the windows and GN did something.
  CHECK(Differing(resident[0], resident[2]) > n / 2);
  CHECK(Differing(resident[1], resident[3]) > n / 2);
}

TEST_CASE("corrector spill: a failed write keeps the frames resident and names the file") {
  const Orbit orbit;
  const int n = 1500;
  rlimit old{};
  REQUIRE(getrlimit(RLIMIT_FSIZE, &old) == 0);
  const auto prev = std::signal(SIGXFSZ, SIG_IGN);  // a write past the limit fails with EFBIG instead
  Corrector spill(SpillConfig()), resident(SpillConfig());
  spill.SpillSettled("");
  rlimit small = old;
  small.rlim_cur = 64 * 1024;  // 128 frames' records
  REQUIRE(setrlimit(RLIMIT_FSIZE, &small) == 0);
  Stream(orbit, n, &spill, [](int) {});
  REQUIRE(setrlimit(RLIMIT_FSIZE, &old) == 0);
  std::signal(SIGXFSZ, prev);
  Stream(orbit, n, &resident, [](int) {});
  const Status st = spill.spill_status();
  REQUIRE_FALSE(st.ok());
  CHECK(st.message().find("cannot write the corrector's spill file (unnamed, in ") == 0);
  CHECK(spill.spilled_frames() > 0);
  CHECK(spill.spilled_frames() <= 128);
  CHECK(spill.resident_frames() == n - spill.spilled_frames());
  for (const Stage s : kStages) CHECK(Differing(Poses(spill, s), Poses(resident, s)) == 0);
}

TEST_CASE("corrector spill: without scale recalibration every frame settles as it comes") {
  const Orbit orbit;
  const int n = 1000;
  Config cfg;
  cfg.corrector.recalibrate_scale = false;
  Corrector spill(cfg), resident(cfg);
  spill.SpillSettled("");
  Stream(orbit, n, &spill, [&](int) { CHECK(spill.resident_frames() <= 64); });
  Stream(orbit, n, &resident, [](int) {});
  REQUIRE(spill.spill_status().ok());
  CHECK(spill.spilled_frames() >= n - 64);
  for (const Stage s : kStages) CHECK(Differing(Poses(spill, s), Poses(resident, s)) == 0);
}
