// Loop closure: retrieval on synthetic descriptors finds the revisit, verification rejects weak measurements,
// and on the real 7-Scenes revisit (frames ~620–680 ↔ ~165–185) descriptor retrieval + ICP verification +
// Sim(3) PGO lower the ATE of a drifting trajectory.
#include <doctest/doctest.h>

#include <cmath>
#include <cstdio>
#include <ctime>
#include <fstream>
#include <map>
#include <random>

#include "surecore/eval/eval_ate.h"
#include "surecore/io/image_io.h"
#include "surecore/loop_closure.h"
#include "surecore/pose_graph.h"
#include "surecore/vocabulary.h"
#include "tests/seven_scenes.h"
#include "tests/test_support.h"

using namespace sure::core;

namespace {

// A place descriptor: random Fourier features of the 2-D position (similar positions → similar descriptors).
Eigen::VectorXf place_descriptor(const Eigen::Vector2d& p, std::mt19937& noise_rng, double noise) {
  static const auto features = [] {
    std::mt19937 rng(99);
    std::normal_distribution<double> nd(0, 1);
    std::uniform_real_distribution<double> ud(0, 2 * M_PI);
    std::vector<std::pair<Eigen::Vector2d, double>> f(128);
    for (auto& [w, b] : f) w = Eigen::Vector2d(nd(rng), nd(rng)) * 2.0, b = ud(rng);  // length scale ~0.5 m
    return f;
  }();
  std::normal_distribution<float> nd(0.f, 1.f);
  Eigen::VectorXf d(features.size());
  for (size_t k = 0; k < features.size(); ++k)
    d[k] = float(std::cos(features[k].first.dot(p) + features[k].second)) + float(noise) * nd(noise_rng);
  return d;
}

}  // namespace

TEST_CASE("loop: retrieval finds the revisit pairs on synthetic descriptors, with exclusion, NMS and top-k") {
  // A path along x from 0 to 15 m (frames 0–299), then back over x ∈ [2, 3] m at frames 400–419 after a
  // detour far away (frames 300–399 and 420–499 at y = 20 m).
  std::vector<Eigen::Vector2d> pos;
  for (int k = 0; k < 300; ++k) pos.emplace_back(0.05 * k, 0.0);
  for (int k = 300; k < 400; ++k) pos.emplace_back(0.05 * (k - 300), 20.0);
  for (int k = 400; k < 420; ++k) pos.emplace_back(2.0 + 0.05 * (k - 400), 0.02);
  for (int k = 420; k < 500; ++k) pos.emplace_back(10.0 + 0.05 * (k - 420), 20.0 + 0.3 * (k - 420));
  std::mt19937 rng(1);
  std::vector<Eigen::VectorXf> desc;
  for (const auto& p : pos) desc.push_back(place_descriptor(p, rng, 0.05));
  RetrievalConfig cfg;  // threshold 0.85, NMS 25, top-5
  cfg.min_gap = 30;
  const std::vector<LoopCandidate> loops = RetrieveLoops(desc, cfg);
  REQUIRE(!loops.empty());
  // Every retrieved pair is a true revisit: queries 400–419 matching frames 40–59 (same x, ±0.1 m).
  for (const LoopCandidate& c : loops) {
    CAPTURE(c.query);
    CAPTURE(c.match);
    CHECK(c.query - c.match > cfg.min_gap);
    CHECK((pos[c.query] - pos[c.match]).norm() < 0.15);
    CHECK(c.similarity >= cfg.min_similarity);
  }
  // NMS across queries leaves one pair for the single revisit segment (20 frames < the 25-frame radius).
  CHECK(loops.size() == 1);
  CHECK(loops[0].query >= 400);
  CHECK(loops[0].query < 420);

  // Online: the query at frame 410 sees candidates only among earlier frames, best first, ≤ top_k, NMS'd.
  LoopRetriever online(cfg);
  for (int k = 0; k < 410; ++k) online.Add(k, desc[k]);
  const std::vector<LoopCandidate> c410 = online.Query(410, desc[410]);
  REQUIRE(!c410.empty());
  CHECK(int(c410.size()) <= cfg.top_k);
  CHECK(std::abs(c410[0].match - 50) <= 2);
  for (size_t k = 1; k < c410.size(); ++k) {
    CHECK(c410[k].similarity <= c410[k - 1].similarity);
    CHECK(std::abs(c410[k].match - c410[0].match) > cfg.nms_radius);
  }
  // Temporal exclusion: a frame never matches its own neighbourhood.
  RetrievalConfig wide = cfg;
  wide.min_similarity = -1.0;
  LoopRetriever ex(wide);
  for (int k = 0; k < 100; ++k) ex.Add(k, desc[k]);
  for (const LoopCandidate& c : ex.Query(100, desc[100])) CHECK(100 - c.match > wide.min_gap);
  // Degenerate descriptors are ignored, never NaN.
  CHECK(CosineSimilarity(Eigen::VectorXf::Zero(4), Eigen::VectorXf::Ones(4)) == 0.0);
  CHECK(online.Query(411, Eigen::VectorXf()).empty());
}

TEST_CASE("loop: verification rejects weak measurements and weights accepted ones") {
  LoopVerifyConfig cfg;
  LoopMeasurement m;
  m.i = 10;
  m.j = 200;
  m.i_T_j = Sim3(so3_exp(Eigen::Vector3d(0, 0.1, 0)), Eigen::Vector3d(0.2, 0, 0));
  m.samples = 160 * 120;
  m.inliers = 2400;
  m.inlier_ratio = 0.7;
  m.rmse = 0.01;
  m.min_eigenvalue = 0.01;
  const Sim3 estimate = m.i_T_j * sim3_exp((Vector7d() << 0.1, 0, 0, 0, 0.05, 0, 0.01).finished());
  LoopDecision d = VerifyLoop(m, estimate, cfg);
  REQUIRE(d.accepted);
  CHECK(d.edge.i == 10);
  CHECK(d.edge.j == 200);
  CHECK(d.edge.information(0, 0) == doctest::Approx(0.01 * std::sqrt(2400.0 / 24.0)));
  struct Bad {
    const char* what;
    LoopMeasurement m;
  };
  std::vector<Bad> bad(5, {"", m});
  bad[0] = {"too few inliers", m}, bad[0].m.inliers = 100;
  bad[1] = {"inlier ratio", m}, bad[1].m.inlier_ratio = 0.05;
  bad[2] = {"inlier RMSE", m}, bad[2].m.rmse = 0.2;
  bad[3] = {"degenerate", m}, bad[3].m.min_eigenvalue = 1e-6;
  bad[4] = {"non-finite", m}, bad[4].m.i_T_j.t.x() = std::nan("");
  for (const Bad& b : bad) {
    CAPTURE(std::string(b.what));
    d = VerifyLoop(b.m, estimate, cfg);
    CHECK(!d.accepted);
    CHECK(d.reason.find(b.what) != std::string::npos);
  }
  const Sim3 far = Sim3(so3_exp(Eigen::Vector3d(0, 1.2, 0)), Eigen::Vector3d::Zero());
  d = VerifyLoop(m, far, cfg);
  CHECK(!d.accepted);
  CHECK(d.reason.find("rotation disagrees") != std::string::npos);
  const Sim3 shifted(m.i_T_j.R, m.i_T_j.t + Eigen::Vector3d(0, 0, 0.8));
  d = VerifyLoop(m, shifted, cfg);
  CHECK(!d.accepted);
  CHECK(d.reason.find("translation disagrees") != std::string::npos);
}

// ---- 7-Scenes real data ----
namespace {

namespace ss = sure::test::seven_scenes;

std::string frame_path(int k, const char* what) {
  return ss::FramePath(k, what);
}

Eigen::Isometry3d read_pose(int k) {
  Eigen::Isometry3d T;
  if (!ss::ReadPose(frame_path(k, "pose.txt"), &T))
    FAIL(frame_path(k, "pose.txt") << ": missing or not 16 numbers");
  return T;
}

std::vector<float> read_depth_m(int k) {
  std::vector<uint16_t> mm;
  int w = 0, h = 0;
  REQUIRE(ss::ReadDepthMm(frame_path(k, "depth.png"), 1, &mm, &w, &h));
  std::vector<float> d(mm.size());
  for (size_t i = 0; i < d.size(); ++i)
    d[i] = (mm[i] == 0 || mm[i] == 65535) ? std::nanf("") : float(mm[i]) * 1e-3f;
  return d;
}

double ate_sim3(const std::vector<Sim3>& est, const std::vector<Eigen::Isometry3d>& gt) {
  Eigen::Matrix3Xd x(3, est.size() - 1), y(3, est.size() - 1);  // frame 0 excluded, as SURE-Map's runner
  for (size_t k = 1; k < est.size(); ++k) x.col(k - 1) = est[k].t, y.col(k - 1) = gt[k].translation();
  AteResult r;
  REQUIRE(ComputeAtePositions(x, y, Alignment::kSim3, &r).ok());
  return r.stats.rmse;
}

}  // namespace

TEST_CASE("loop: 7-Scenes revisit — thumbnail/histogram retrieval, ICP verification, PGO lowers the ATE") {
  if (!sure::test::have_shared(ss::kDir + "/frame-000699.depth.png")) return;
  const int n = 700, kf_step = 5, W = 640, H = 480;
  const Pinhole K{585.0, 585.0, 320.0, 240.0};  // camera-intrinsics.txt of this copy
  std::vector<Eigen::Isometry3d> gt(n);
  for (int k = 0; k < n; ++k) gt[k] = read_pose(k);

  // Simulated streaming odometry: each relative motion with a slowly growing scale error (up to +25 %), a yaw
  // bias of 0.02°/frame and 1 mm translation noise, chained from frame 0.
  std::mt19937 rng(2026);
  std::normal_distribution<double> nd(0, 1);
  std::vector<Sim3> est(n);
  est[0] = Sim3(gt[0]);
  PoseGraph graph;
  graph.AddNode(est[0]);
  for (int k = 1; k < n; ++k) {
    Sim3 rel(gt[k - 1].inverse() * gt[k]);
    rel.t = rel.t * (1.0 + 0.25 * k / n) + 1e-3 * Eigen::Vector3d(nd(rng), nd(rng), nd(rng));
    rel.R = rel.R * so3_exp(Eigen::Vector3d(0, 3.5e-4, 0));
    est[k] = est[k - 1] * rel;
    graph.AddNode(est[k]);
    graph.AddEdge({k - 1, k, rel, IsotropicInformation(1.0)});
  }
  const double ate_before = ate_sim3(est, gt);

  // Retrieval over keyframes (every 5th frame) with a colour-histogram descriptor (no backbone runs here).
  std::vector<int> kf;
  std::vector<Eigen::VectorXf> desc;
  for (int k = 0; k < n; k += kf_step) {
    sure::ImageU8 im;
    REQUIRE(ss::ReadColor(frame_path(k, "color.jpg"), 1, &im));
    kf.push_back(k);
    desc.push_back(ColorHistogramDescriptor(im.rgb.data(), im.width, im.height));
  }
  RetrievalConfig rc;
  rc.min_gap = 100 / kf_step;  // 100 frames
  rc.nms_radius = 2;  // 10 frames: keep several candidates per revisit for verification to choose from
  rc.top_k = 3;
  rc.min_similarity = 0.8;
  const std::vector<LoopCandidate> cands = RetrieveLoops(desc, rc);
  MESSAGE("7-Scenes retrieval: ", cands.size(), " candidates over ", kf.size(), " keyframes");

  // Verification: ICP between the two frames' depth maps, initialised from the drifting estimate and from the
  // identity (a revisit is a nearby view); the better-supported result is the measurement.
  LoopVerifyConfig vc;
  IcpConfig ic;
  int accepted = 0, in_window = 0;
  std::vector<double> t_err;
  const std::clock_t c0 = std::clock();
  for (const LoopCandidate& c : cands) {
    const int i = kf[c.match], j = kf[c.query];
    const std::vector<float> di = read_depth_m(i), dj = read_depth_m(j);
    const DepthMap mi{di.data(), W, H, W}, mj{dj.data(), W, H, W};
    const Sim3 est_i_T_j = est[i].inverse() * est[j];
    IcpResult best;
    for (const Eigen::Isometry3d& init :
         {est_i_T_j.isometry(), Eigen::Isometry3d(Eigen::Isometry3d::Identity())}) {
      const IcpResult r = PointToPlaneIcp(mj, K, mi, K, init, ic);
      if (r.converged && r.inliers > best.inliers) best = r;
    }
    const LoopDecision d = VerifyLoop(MeasurementFromIcp(i, j, best), est_i_T_j, vc);
    const Eigen::Isometry3d gt_i_T_j = gt[i].inverse() * gt[j];
    const double err = (best.target_T_source.translation() - gt_i_T_j.translation()).norm();
    std::printf("  loop %3d <- %3d sim %.3f: %s (inliers %d, ratio %.2f, rmse %.4f) ICP vs GT %.3f m\n", i, j,
                c.similarity, d.reason.c_str(), best.inliers, best.inlier_ratio, best.rmse, err);
    if (!d.accepted) continue;
    ++accepted;
    t_err.push_back(err);
    in_window += (j >= 615 && j <= 685 && i >= 160 && i <= 195);
    graph.AddEdge(d.edge);
  }
  const double icp_ms = 1e3 * double(std::clock() - c0) / CLOCKS_PER_SEC;
  REQUIRE(accepted > 0);
  std::sort(t_err.begin(), t_err.end());
  const double median_err = t_err[t_err.size() / 2];
  const PgoSummary s = graph.Optimize(PgoConfig{});
  const double ate_after = ate_sim3(graph.nodes(), gt);
  std::printf(
      "7-Scenes LOOP stage: %d of %zu candidates accepted (%d in the 620-680 <-> 165-185 window), median "
      "ICP translation error vs GT %.3f m, verification %.0f ms CPU; PGO %s in %d iterations; "
      "ATE (Sim3, frame 0 excluded) %.4f m -> %.4f m (%.0f %% lower)\n",
      accepted, cands.size(), in_window, median_err, icp_ms, ToString(s.status), s.iterations, ate_before,
      ate_after, 100.0 * (1.0 - ate_after / ate_before));
  CHECK(in_window > 0);
  CHECK(median_err < 0.05);   // verified loops agree with the ground truth to a few cm ...
  CHECK(t_err.back() < 0.1);  // ... and no false loop (those are ~1 m off) got through
  CHECK(s.ok());
  CHECK(ate_after < 0.8 * ate_before);
}

TEST_CASE("loop: bag of binary words ranks the revisited keyframe first once two queries agree") {
  // Keyframes every 5 frames along a path: each keeps half of its predecessor's 300 descriptors (a moving
  // camera's overlap) and sees 150 new random ones; keyframes 30–32 revisit keyframes 3–5: 80 % of their
  // descriptors with 8 of 256 bits flipped, 20 % new.
  std::mt19937_64 rng(3);
  const auto random_descriptor = [&] { return BinaryDescriptor{rng(), rng(), rng(), rng()}; };
  std::vector<std::vector<BinaryDescriptor>> places(30);
  for (size_t p = 0; p < places.size(); ++p)
    for (int k = 0; k < 300; ++k)
      places[p].push_back(p > 0 && k < 150 ? places[p - 1][150 + k] : random_descriptor());
  RetrievalConfig cfg;
  cfg.min_gap = 50;
  cfg.vocabulary_keyframes = 10;
  cfg.vocabulary_words = 200;
  BowRetriever bow(cfg);
  std::map<int, std::vector<LoopCandidate>> found;
  for (int k = 0; k < 33; ++k) {
    std::vector<BinaryDescriptor> d = places[k < 30 ? k : k - 27];
    if (k >= 30)
      for (BinaryDescriptor& x : d) {
        if (rng() % 5 == 0) x = random_descriptor();
        for (int b = 0; b < 8; ++b) x[rng() % 4] ^= uint64_t(1) << (rng() % 64);
      }
    found[5 * k] = bow.QueryAndAdd(5 * k, d);
    CHECK(bow.ready() == (k >= 9));
    for (const LoopCandidate& c : found[5 * k]) CHECK(c.query - c.match > cfg.min_gap);
  }
  for (int k = 31; k < 33; ++k) {  // the second and third revisiting keyframes: consistent with the first
    REQUIRE(!found[5 * k].empty());
    CHECK(found[5 * k][0].match == 5 * (k - 27));
  }
  bow.Remove(20);
  CHECK(bow.bytes() > 0);
}
