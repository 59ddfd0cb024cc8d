// Loop closure on real revisits (issue 17): 600 real 7-Scenes frames (100–699 of the 700-frame copy) with a
// streaming model's errors added (sevenscenes_sim.h: segment-wise scale drift, translation and rotation
// noise and drift, bad frames, smooth depth errors, windows at their own scale), fed to the online Corrector
// with loop closure at its default options and colour-histogram descriptors at the fixed keyframes.
//   true loop pairs (ground truth): |i − j| > 100 frames, camera centres < 0.3 m apart, optical axes < 20°;
//   recall:     the fraction of true pairs between fixed keyframes that an accepted loop covers (both ends
//               within ±10 frames);
//   precision:  the fraction of accepted loops whose measured relative pose is right: within 10 cm and 5° of
//               the ground truth's (a wrong loop is worse than none); also reported: the fraction whose two
//               frames are a true pair by the definition above (any gap), a stricter notion (a correct loop
//               between views 0.4 m apart is not a wrong one);
//   ATE:        Sim(3)-aligned RMSE of the corrected trajectory, with and without loop closure.
#include <doctest/doctest.h>

#include <cmath>
#include <cstdio>
#include <ctime>
#include <map>
#include <memory>
#include <string>

#include "surecore/corrector.h"
#include "surecore/io/image_io.h"
#include "tests/surecore/pose_ate.h"
#include "tests/surecore/sevenscenes_sim.h"
#include "tests/test_support.h"

using namespace sure::core;

namespace {

constexpr int kFirst = 100, kFrames = 600;
const std::string kScenes = "data/7scenes-700";

struct RealStream {
  sure::test::SevenScenesData data;         // frames kFirst … kFirst + kFrames − 1, depth 160 × 120
  std::vector<Eigen::VectorXf> descriptor;  // colour histograms of the fixed keyframes (every 5th frame)
  std::vector<std::vector<uint8_t>> gray;   // grey images of the fixed keyframes, 320 × 240
  int gray_w = 0, gray_h = 0;
};

const RealStream& Stream() {
  static const RealStream s = [] {
    RealStream r;
    std::string error;
    const std::string dir = (sure::test::shared_dir() / kScenes).string();
    REQUIRE_MESSAGE(sure::test::LoadSevenScenes(dir, kFirst + kFrames, 1, 4, &r.data, &error), error);
    r.data.frame_ids.erase(r.data.frame_ids.begin(), r.data.frame_ids.begin() + kFirst);
    r.data.gt.erase(r.data.gt.begin(), r.data.gt.begin() + kFirst);
    r.data.depth.erase(r.data.depth.begin(), r.data.depth.begin() + kFirst);
    r.descriptor.resize(kFrames);
    r.gray.resize(kFrames);
    for (int k = 0; k < kFrames; k += 5) {
      sure::ImageU8 im;
      REQUIRE(sure::test::seven_scenes::ReadColor(
          sure::test::seven_scenes::FramePath(kFirst + k, "color.jpg", dir), 1, &im));
      r.descriptor[k] = ColorHistogramDescriptor(im.rgb.data(), im.width, im.height);
      r.gray[k] = GrayFromRgb(im.rgb.data(), im.width, im.height, 2, &r.gray_w, &r.gray_h);
    }
    return r;
  }();
  return s;
}

double ThreadSeconds() {  // CPU time of this thread (the corrector runs on it): not disturbed by other load
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

bool Overlap(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b) {
  const double d = (a.translation() - b.translation()).norm();
  const double cosang = a.linear().col(2).dot(b.linear().col(2));
  return d < 0.3 && cosang > std::cos(20.0 * M_PI / 180.0);
}

struct LoopScore {
  int candidates = 0, accepted = 0, accepted_true = 0, accepted_pairs = 0, true_pairs = 0, covered = 0;
  int queries = 0, top1_true = 0;  // keyframes with a true partner; those whose best candidate is one
  double ate_raw = 0, ate_off = 0, ate_on = 0, loop_ms_per_keyframe = 0, loop_ms_per_frame = 0;
  double precision() const { return accepted ? double(accepted_true) / accepted : 1.0; }
  double recall() const { return true_pairs ? double(covered) / true_pairs : 0.0; }
  double recall_at_1() const { return queries ? double(top1_true) / queries : 0.0; }
};

double RunCorrector(const sure::test::StreamSimulator& sim, bool loops, bool features,
                    std::unique_ptr<Corrector>* keep, double* seconds) {
  const RealStream& s = Stream();
  Config cfg;
  cfg.gn.pixel_stride = 1;
  cfg.loop.enabled = loops;
  auto corr = std::make_unique<Corrector>(cfg);
  const double t0 = ThreadSeconds();
  sure::test::FeedStream(sim, kFrames, 7, corr.get(), [&](int i, FrameInput* in) {
    in->descriptor = s.descriptor[i];
    if (features && !s.gray[i].empty()) in->gray = {s.gray[i].data(), s.gray_w, s.gray_h, s.gray_w};
  });
  *seconds = ThreadSeconds() - t0;
  const double ate = sure::test::AteSim3(corr->CorrectedPoses(), s.data.gt, 1);
  *keep = std::move(corr);
  return ate;
}

LoopScore Score(const sure::test::SimOptions& opt, const char* name, bool features) {
  const RealStream& s = Stream();
  const std::vector<Eigen::Isometry3d>& gt = s.data.gt;
  const sure::test::StreamSimulator sim(s.data, opt);
  LoopScore sc;
  std::unique_ptr<Corrector> off, on;
  double t_off = 0, t_on = 0;
  sc.ate_raw = sure::test::AteSim3(sim.raw(), gt, 1);
  sc.ate_off = RunCorrector(sim, false, features, &off, &t_off);
  sc.ate_on = RunCorrector(sim, true, features, &on, &t_on);
  sc.loop_ms_per_keyframe = 1e3 * (t_on - t_off) / (kFrames / 5);
  sc.loop_ms_per_frame = 1e3 * (t_on - t_off) / kFrames;
  std::vector<std::pair<int, int>> accepted;
  std::map<std::string, int> reasons;  // rejections by reason (numbers stripped)
  for (const LoopRecord& l : on->loops()) {
    ++sc.candidates;
    if (!l.accepted) {
      ++reasons[l.reason.substr(0, l.reason.find_first_of("(0123456789"))];
      continue;
    }
    ++sc.accepted;
    accepted.emplace_back(l.i, l.j);
    const Eigen::Isometry3d g = gt[l.i].inverse() * gt[l.j];
    const double et = (l.i_T_j.t - g.translation()).norm(),
                 er = so3_log(g.linear().transpose() * l.i_T_j.R).norm();
    const bool ok = et < 0.1 && er < 5.0 * M_PI / 180.0;
    sc.accepted_true += ok;
    sc.accepted_pairs += Overlap(gt[l.i], gt[l.j]);
    if (!ok)
      std::printf("  %s: WRONG loop %d <- %d accepted: %.3f m, %.1f deg from the ground truth\n", name, l.i,
                  l.j, et, er * 180 / M_PI);
  }
  std::map<int, const LoopRecord*> top;  // per query j: its most similar candidate
  for (const LoopRecord& l : on->loops())
    if (auto [it, fresh] = top.emplace(l.j, &l); !fresh && l.similarity > it->second->similarity)
      it->second = &l;
  for (int j = 0; j < kFrames; j += 5) {
    bool has_partner = false;
    for (int i = 0; i + 100 < j; i += 5) has_partner = has_partner || Overlap(gt[i], gt[j]);
    if (!has_partner) continue;
    ++sc.queries;
    const auto it = top.find(j);
    sc.top1_true += it != top.end() && Overlap(gt[it->second->i], gt[j]);
  }
  for (int j = 0; j < kFrames; j += 5)
    for (int i = 0; i + 100 < j; i += 5) {
      if (!Overlap(gt[i], gt[j])) continue;
      ++sc.true_pairs;
      bool hit = false;
      for (const auto& [a, b] : accepted) hit = hit || (std::abs(a - i) <= 10 && std::abs(b - j) <= 10);
      sc.covered += hit;
    }
  std::printf(
      "7-Scenes real revisits [%s%s]: %d candidates, %d accepted (%d right: precision %.3f; %d true pairs), "
      "recall %.3f of %d true pairs, retrieval recall@1 %.3f of %d queries; ATE raw %.4f m, %.4f m without "
      "loop closure, "
      "%.4f m with (%.0f %% lower); loop "
      "handling %.1f ms per keyframe (%.1f ms per frame)\n",
      name, features ? "" : ", no image features", sc.candidates, sc.accepted, sc.accepted_true,
      sc.precision(), sc.accepted_pairs, sc.recall(), sc.true_pairs, sc.recall_at_1(), sc.queries, sc.ate_raw,
      sc.ate_off, sc.ate_on, 100.0 * (1.0 - sc.ate_on / sc.ate_off), sc.loop_ms_per_keyframe,
      sc.loop_ms_per_frame);
  for (const auto& [why, count] : reasons) std::printf("    rejected %3d: %s\n", count, why.c_str());
  return sc;
}

}  // namespace

TEST_CASE("loop real: 7-Scenes revisit streams — precise loops that cut the ATE (issue 17)") {
  if (!sure::test::have_shared(kScenes + "/frame-000699.color.jpg")) return;
  struct Profile {
    const char* name;
    sure::test::SimOptions opt;
  };
  std::vector<Profile> profiles(3);
  profiles[0].name = "seed 42, rotation drift 0.03 deg/frame";
  profiles[0].opt.rot_noise = 0.001;
  profiles[0].opt.rot_drift = 0.0005;
  profiles[1].name = "seed 7, rotation drift -0.05 deg/frame, stronger scale drift";
  profiles[1].opt.seed = 7;
  profiles[1].opt.rot_noise = 0.0015;
  profiles[1].opt.rot_drift = -0.0009;
  profiles[1].opt.drift = {{0, 1.0}, {150, 1.4}, {300, 0.75}, {450, 1.2}};
  profiles[2].name = "seed 11, translation noise 4 mm, no rotation drift";
  profiles[2].opt.seed = 11;
  profiles[2].opt.trans_noise = 0.004;
  profiles[2].opt.rot_noise = 0.001;
  for (const Profile& p : profiles) {
    const LoopScore sc = Score(p.opt, p.name, true);
    CHECK(sc.precision() >= 0.95);
    CHECK(sc.ate_on <= sc.ate_off);
    CHECK(sc.ate_on <= 0.8 * sc.ate_off);
    CHECK(sc.recall() > 0.12);           // a pin (measured 0.16–0.42), not a target
    CHECK(sc.loop_ms_per_frame < 15.0);  // within the per-frame correction budget on average
  }
}
