// Loop closure at the camera's own resolution and under real scale drift (issue 26): the same real 7-Scenes
// revisits (frames 100–698, every second one: 300 stream frames) at 160×120, 320×240, 518×392 and 640×480
// (depth, grey image and retrieval image resampled from the dataset's 640×480), each with a mild and a strong
// segment-wise scale drift that the depth follows as a streaming model's does (sevenscenes_sim.h,
// drift_depth), rotation noise and 1 % depth noise, fed to the online Corrector with loop closure at its
// default options.
//   true pairs:  |i − j| > 50 stream frames, camera centres < 0.3 m apart, optical axes < 20° (ground truth);
//   right loop:  its measured Sim(3), brought to metres by the simulated depth scale of frame i, within 10 cm
//                and 5° of the ground truth's relative pose, its scale within 5 % of the simulated ratio;
//   recall:      the fraction of true pairs between fixed keyframes that an accepted loop covers (both ends
//                within ±5 stream frames); retrieval recall@k: the fraction of keyframes with a true partner
//                that have one among their first k candidates;
//   ATE:         Sim(3)-aligned RMSE of the corrected trajectory (scale recalibration on), without and with
//                loop closure.
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <map>
#include <memory>
#include <string>

#include "surecore/corrector.h"
#include "tests/surecore/pose_ate.h"
#include "tests/surecore/sevenscenes_sim.h"
#include "tests/test_support.h"

using namespace sure::core;

namespace {

constexpr int kFirst = 100, kFrames = 300, kStep = 2, kKeyStride = 5, kMinGap = 50;
const std::string kScenes = "data/7scenes-700";

struct Base {  // the dataset's own 640 × 480 frames
  sure::test::SevenScenesData data;
  std::vector<sure::ImageU8> color;  // of the fixed keyframes (every kKeyStride-th stream frame)
};

const Base& Native() {
  static const Base b = [] {
    Base r;
    std::string error;
    const std::string dir = (sure::test::shared_dir() / kScenes).string();
    sure::test::SevenScenesData all;
    REQUIRE_MESSAGE(sure::test::LoadSevenScenes(dir, kFirst + kFrames * kStep, kStep, 1, &all, &error),
                    error);
    const int skip = kFirst / kStep;
    r.data = all;
    r.data.frame_ids.assign(all.frame_ids.begin() + skip, all.frame_ids.end());
    r.data.gt.assign(all.gt.begin() + skip, all.gt.end());
    r.data.depth.assign(all.depth.begin() + skip, all.depth.end());
    r.color.resize(kFrames);
    for (int k = 0; k < kFrames; k += kKeyStride)
      REQUIRE(sure::test::seven_scenes::ReadColor(
          sure::test::seven_scenes::FramePath(r.data.frame_ids[k], "color.jpg", dir), 1, &r.color[k]));
    return r;
  }();
  return b;
}

// A stream at w × h: depth by the nearest source pixel, colour box-averaged over each pixel's footprint,
// intrinsics scaled per axis (pixel centres kept).
struct Stream {
  sure::test::SevenScenesData data;
  std::vector<Eigen::VectorXf> descriptor;
  std::vector<std::vector<uint8_t>> gray;
};

Stream Resampled(int w, int h) {
  const Base& b = Native();
  const int W = b.data.w, H = b.data.h;
  const double sx = double(w) / W, sy = double(h) / H;
  Stream s;
  s.data.w = w;
  s.data.h = h;
  s.data.frame_ids = b.data.frame_ids;
  s.data.gt = b.data.gt;
  const Pinhole& K = b.data.K;
  s.data.K = {K.fx * sx, K.fy * sy, (K.cx + 0.5) * sx - 0.5, (K.cy + 0.5) * sy - 0.5};
  for (const std::vector<float>& d : b.data.depth) {
    std::vector<float> o(size_t(w) * h);
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x)
        o[size_t(y) * w + x] =
            d[size_t(std::min(H - 1, int((y + 0.5) / sy))) * W + std::min(W - 1, int((x + 0.5) / sx))];
    s.data.depth.push_back(std::move(o));
  }
  s.descriptor.resize(kFrames);
  s.gray.resize(kFrames);
  for (int k = 0; k < kFrames; k += kKeyStride) {
    const sure::ImageU8& c = b.color[k];
    std::vector<uint8_t> rgb(size_t(w) * h * 3);
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x) {
        const int x0 = x * c.width / w, x1 = std::max(x0 + 1, (x + 1) * c.width / w);
        const int y0 = y * c.height / h, y1 = std::max(y0 + 1, (y + 1) * c.height / h);
        for (int ch = 0; ch < 3; ++ch) {
          int sum = 0;
          for (int yy = y0; yy < y1; ++yy)
            for (int xx = x0; xx < x1; ++xx) sum += c.pixel(xx, yy)[ch];
          rgb[(size_t(y) * w + x) * 3 + ch] =
              uint8_t((sum + (x1 - x0) * (y1 - y0) / 2) / ((x1 - x0) * (y1 - y0)));
        }
      }
    s.descriptor[k] = ColorHistogramDescriptor(rgb.data(), w, h);
    int gw = 0, gh = 0;
    s.gray[k] = GrayFromRgb(rgb.data(), w, h, 1, &gw, &gh);
  }
  return s;
}

double ThreadSeconds() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

bool Overlap(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b) {
  const double d = (a.translation() - b.translation()).norm();
  return d < 0.3 && a.linear().col(2).dot(b.linear().col(2)) > std::cos(20.0 * M_PI / 180.0);
}

double DepthScale(const sure::test::SimOptions& opt, int i) {  // the simulated depth scale of stream frame i
  double s = 1.0;
  for (const auto& [from, v] : opt.drift)
    if (i >= from) s = v;
  return s;
}

struct Row {
  int candidates = 0, true_candidates = 0, accepted = 0, right = 0, true_pairs = 0, covered = 0;
  int queries = 0, at1 = 0, at5 = 0;
  double ate_off = 0, ate_on = 0, ms_frame = 0, ms_key = 0;
  double precision() const { return accepted ? double(right) / accepted : 1.0; }
  double recall() const { return true_pairs ? double(covered) / true_pairs : 0.0; }
};

std::unique_ptr<Corrector> Run(const Stream& s, const sure::test::StreamSimulator& sim, bool loops) {
  Config cfg;
  cfg.gn.pixel_stride = std::max(1, s.data.w / 160);
  cfg.loop.enabled = loops;
  auto corr = std::make_unique<Corrector>(cfg);
  sure::test::FeedStream(sim, kFrames, 7, corr.get(), [&](int i, FrameInput* in) {
    in->descriptor = s.descriptor[i];
    if (!s.gray[i].empty()) in->gray = {s.gray[i].data(), s.data.w, s.data.h, s.data.w};
  });
  return corr;
}

Row Score(const Stream& s, const sure::test::SimOptions& opt) {
  const std::vector<Eigen::Isometry3d>& gt = s.data.gt;
  const sure::test::StreamSimulator sim(s.data, opt);
  Row row;
  double t0 = ThreadSeconds();
  const std::unique_ptr<Corrector> off = Run(s, sim, false);
  const double t_off = ThreadSeconds() - t0;
  t0 = ThreadSeconds();
  const std::unique_ptr<Corrector> on = Run(s, sim, true);
  const double t_on = ThreadSeconds() - t0;
  row.ms_frame = 1e3 * t_on / kFrames;
  row.ms_key = 1e3 * (t_on - t_off) / (kFrames / kKeyStride);
  row.ate_off = sure::test::AteSim3(off->CorrectedPoses(), gt, 1);
  row.ate_on = sure::test::AteSim3(on->CorrectedPoses(), gt, 1);
  std::vector<std::pair<int, int>> accepted;
  std::map<int, std::vector<const LoopRecord*>> by_query;
  std::map<std::string, int> reasons;
  const std::vector<LoopRecord> loops = on->loops();
  for (const LoopRecord& l : loops) {
    ++row.candidates;
    const bool pair = Overlap(gt[l.i], gt[l.j]) && l.j - l.i > kMinGap;
    row.true_candidates += pair;
    by_query[l.j].push_back(&l);
    if (!l.accepted) {
      if (pair) ++reasons[l.reason.substr(0, l.reason.find_first_of("(0123456789"))];
      continue;
    }
    ++row.accepted;
    accepted.emplace_back(l.i, l.j);
    const Eigen::Isometry3d g = gt[l.i].inverse() * gt[l.j];
    const double di = DepthScale(opt, l.i), dj = DepthScale(opt, l.j);
    const double et = (l.i_T_j.t / di - g.translation()).norm(),
                 er = so3_log(g.linear().transpose() * l.i_T_j.R).norm(),
                 es = std::abs(l.i_T_j.s / (di / dj) - 1.0);
    const bool ok = et < 0.1 && er < 5.0 * M_PI / 180.0 && es < 0.05;
    row.right += ok;
    if (!ok)
      std::printf("    WRONG loop %d <- %d: %.3f m, %.1f deg, scale %.3f off\n", l.i, l.j, et,
                  er * 180 / M_PI, es);
  }
  for (int j = 0; j < kFrames; j += kKeyStride) {
    bool partner = false;
    for (int i = 0; i + kMinGap < j; i += kKeyStride) partner = partner || Overlap(gt[i], gt[j]);
    if (!partner) continue;
    ++row.queries;
    std::vector<const LoopRecord*> c = by_query[j];
    std::stable_sort(c.begin(), c.end(),
                     [](const LoopRecord* a, const LoopRecord* b) { return a->similarity > b->similarity; });
    for (size_t k = 0; k < c.size() && k < 5; ++k)
      if (Overlap(gt[c[k]->i], gt[j])) {
        row.at1 += k == 0;
        ++row.at5;
        break;
      }
  }
  for (int j = 0; j < kFrames; j += kKeyStride)
    for (int i = 0; i + kMinGap < j; i += kKeyStride) {
      if (!Overlap(gt[i], gt[j])) continue;
      ++row.true_pairs;
      bool hit = false;
      for (const auto& [a, b] : accepted) hit = hit || (std::abs(a - i) <= 5 && std::abs(b - j) <= 5);
      row.covered += hit;
    }
  for (const auto& [why, n] : reasons) std::printf("    true candidate rejected %3d: %s\n", n, why.c_str());
  return row;
}

}  // namespace

TEST_CASE("loop resolution: the same real revisits at four resolutions under mild and strong scale drift") {
  if (!sure::test::have_shared(kScenes + "/frame-000699.color.jpg")) return;
  struct Drift {
    const char* name;
    std::vector<std::pair<int, double>> steps;
  };
  const Drift drifts[2] = {{"mild", {{0, 1.0}, {75, 1.15}, {150, 0.9}, {225, 1.1}}},
                           {"strong", {{0, 1.0}, {75, 1.4}, {150, 0.7}, {225, 1.25}}}};
  const int sizes[4][2] = {{160, 120}, {320, 240}, {518, 392}, {640, 480}};
  std::printf(
      "resolution drift  | cand true acc right | prec  recall | R@1   R@5   | ATE off -> on [m]    | "
      "ms/frame "
      "ms/keyframe(loops)\n");
  for (const auto& sz : sizes) {
    const Stream s = Resampled(sz[0], sz[1]);
    for (const Drift& d : drifts) {
      sure::test::SimOptions opt;
      opt.drift = d.steps;
      opt.drift_depth = true;
      opt.rot_noise = 0.0005;
      opt.bad_frames = {};
      const Row r = Score(s, opt);
      std::printf(
          "%4dx%-4d  %-6s | %4d %4d %3d %5d | %.3f %.3f  | %.3f %.3f | %.4f -> %.4f (%3.0f%%) | %6.1f "
          "%6.1f\n",
          sz[0], sz[1], d.name, r.candidates, r.true_candidates, r.accepted, r.right, r.precision(),
          r.recall(), r.queries ? double(r.at1) / r.queries : 0.0,
          r.queries ? double(r.at5) / r.queries : 0.0, r.ate_off, r.ate_on,
          100.0 * (1.0 - r.ate_on / r.ate_off), r.ms_frame, r.ms_key);
      std::fflush(stdout);
      CHECK(r.precision() >= 0.95);
      CHECK(r.ate_on <= 0.8 * r.ate_off);
    }
  }
}
