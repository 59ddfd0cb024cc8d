// Evaluation: Umeyama, evo's statistics and TUM association, the evo-exact KITTI 00 value (library and CLI),
// bad input; the dense-reconstruction protocol.
#include <doctest/doctest.h>
#include <sys/wait.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <random>
#include <sstream>

#include "surecore/eval/eval_ate.h"
#include "surecore/eval/eval_recon.h"
#include "surecore/io/ply_io.h"
#include "surecore/kdtree.h"
#include "surecore/lie.h"
#include "tests/json_number.h"
#include "tests/test_support.h"

using namespace sure::core;
namespace fs = std::filesystem;

namespace {

std::string traj_path(const std::string& name) {
  return (sure::test::shared_dir() / "data/trajectories" / name).string();
}

// Runs the CLI, returns its exit code and stdout.
int run_cli(const std::string& args, std::string* out) {
  const fs::path tmp = sure::test::tmp_dir("eval_cli") / "stdout.txt";
  const std::string cmd = (sure::test::bin_dir() / "suremap").string() + " " + args + " > " + tmp.string() +
                          " 2> " + tmp.string() + ".err";
  const int rc = std::system(cmd.c_str());
  std::ifstream f(tmp);
  std::stringstream ss;
  ss << f.rdbuf();
  *out = ss.str();
  return WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
}

using sure::test::json_number;

}  // namespace

TEST_CASE("eval: Umeyama recovers a known similarity and a known rigid motion exactly") {
  std::mt19937 rng(5);
  std::normal_distribution<double> nd(0, 1);
  Eigen::Matrix3Xd x(3, 50);
  for (int k = 0; k < 50; ++k) x.col(k) = Eigen::Vector3d(nd(rng), nd(rng), nd(rng));
  const Eigen::Matrix3d R = so3_exp(Eigen::Vector3d(0.3, -1.2, 2.0));
  const Eigen::Vector3d t(1, -2, 0.5);
  for (double c : {1.0, 0.37, 4.2}) {
    CAPTURE(c);
    const Eigen::Matrix3Xd y = ((c * R) * x).colwise() + t;
    UmeyamaResult u;
    REQUIRE(UmeyamaAlignment(x, y, true, &u).ok());
    CHECK((u.R - R).norm() < 1e-12);
    CHECK(u.scale == doctest::Approx(c).epsilon(1e-12));
    CHECK((u.t - t).norm() < 1e-11);
    AteResult r;
    REQUIRE(ComputeAtePositions(x, y, Alignment::kSim3, &r).ok());
    CHECK(r.stats.rmse < 1e-11);
    REQUIRE(ComputeAtePositions(x, y, Alignment::kSE3, &r).ok());
    CHECK(r.alignment.scale == 1.0);
    if (c == 1.0) CHECK(r.stats.rmse < 1e-11);
    if (c != 1.0) CHECK(r.stats.rmse > 1e-3);
  }
  // A mirrored point set: the best proper rotation, never a reflection.
  Eigen::Matrix3Xd y = x;
  y.row(2) *= -1.0;
  UmeyamaResult u;
  REQUIRE(UmeyamaAlignment(x, y, false, &u).ok());
  CHECK(u.R.determinant() == doctest::Approx(1.0));
  // Degenerate: all points equal.
  const Eigen::Matrix3Xd same = Eigen::Matrix3Xd::Ones(3, 10);
  CHECK(!UmeyamaAlignment(same, same, true, &u).ok());
}

TEST_CASE("eval: error statistics as evo (population std, median of the middle two)") {
  const ErrorStats s = ComputeErrorStats({4.0, 1.0, 3.0, 2.0});
  CHECK(s.rmse == doctest::Approx(std::sqrt(7.5)));
  CHECK(s.mean == doctest::Approx(2.5));
  CHECK(s.median == doctest::Approx(2.5));
  CHECK(s.std == doctest::Approx(std::sqrt(1.25)));
  CHECK(s.min == 1.0);
  CHECK(s.max == 4.0);
  CHECK(s.sse == doctest::Approx(30.0));
  CHECK(ComputeErrorStats({5.0, 1.0, 2.0}).median == 2.0);
}

TEST_CASE("eval: evo-exact ATE of KITTI 00 ORB against ground truth (SE(3)), library and CLI") {
  if (!sure::test::have_shared("data/trajectories/KITTI_00_ORB.txt")) return;
  constexpr double kEvoRmse = 1.3034497;  // evo_ape kitti KITTI_00_gt.txt KITTI_00_ORB.txt -a (stored result)
  constexpr double kTol = 1e-6;
  Trajectory est, ref;
  REQUIRE(ReadKittiTrajectory(traj_path("KITTI_00_ORB.txt"), &est).ok());
  REQUIRE(ReadKittiTrajectory(traj_path("KITTI_00_gt.txt"), &ref).ok());
  CHECK(est.size() == 4541);
  AteOptions opt;
  opt.align = Alignment::kSE3;
  AteResult r;
  REQUIRE(ComputeAte(est, ref, opt, &r).ok());
  MESSAGE("KITTI 00 ORB SE(3) ATE-RMSE = ", r.stats.rmse);
  CHECK(std::abs(r.stats.rmse - kEvoRmse) < kTol);
  CHECK(r.pairs == 4541);
  CHECK(r.alignment.scale == 1.0);
  // Sim(3) can only do better; skipping frame 0 leaves one pair fewer.
  AteOptions sim = opt;
  sim.align = Alignment::kSim3;
  sim.skip_first = true;
  AteResult rs;
  REQUIRE(ComputeAte(est, ref, sim, &rs).ok());
  CHECK(rs.stats.rmse <= r.stats.rmse + 1e-9);
  CHECK(rs.pairs == 4540);

  if (!fs::exists(sure::test::bin_dir() / "suremap")) {
    MESSAGE("SKIP CLI part: ", (sure::test::bin_dir() / "suremap").string(), " not built");
    return;
  }
  std::string out;
  const int rc = run_cli("eval ate --est " + traj_path("KITTI_00_ORB.txt") + " --ref " +
                             traj_path("KITTI_00_gt.txt") + " --format kitti --align se3 --json",
                         &out);
  CAPTURE(out);
  REQUIRE(rc == 0);
  CHECK(std::abs(json_number(out, "rmse") - kEvoRmse) < kTol);
  CHECK(json_number(out, "pairs") == 4541);
  CHECK(json_number(out, "scale") == 1.0);
  for (const char* key : {"mean", "median", "max"}) CHECK(std::isfinite(json_number(out, key)));
  CHECK(run_cli("eval ate --est /nonexistent.txt --ref " + traj_path("KITTI_00_gt.txt") + " --format kitti",
                &out) == 2);
  CHECK(run_cli("eval ate --est a --ref b --align affine", &out) == 2);
  CHECK(run_cli("eval ate --help", &out) == 0);
  CHECK(out.find("--skip-first") != std::string::npos);
}

TEST_CASE("eval: TUM association behaves as evo's matching_time_indices") {
  if (!sure::test::have_shared("data/trajectories/fr2_desk_ORB.txt")) return;
  // Expected pair counts from an independent pure-Python re-implementation of evo's algorithm (for each stamp
  // of the shorter trajectory, argmin |Δt| over the longer one, kept if ≤ 0.01 s): fr1_xyz 785 of 788 (ref
  // 3000 poses), fr2_desk 2174 of 2893 (ref 20957 poses).
  struct Case {
    const char *ref, *est;
    size_t ref_n, est_n, pairs;
  } cases[] = {{"freiburg1_xyz-groundtruth.txt", "freiburg1_xyz-rgbdslam.txt", 3000, 788, 785},
               {"fr2_desk_groundtruth.txt", "fr2_desk_ORB.txt", 20957, 2893, 2174}};
  for (const Case& c : cases) {
    CAPTURE(std::string(c.est));
    Trajectory est, ref;
    REQUIRE(ReadTumTrajectory(traj_path(c.ref), &ref).ok());
    REQUIRE(ReadTumTrajectory(traj_path(c.est), &est).ok());
    CHECK(ref.size() == c.ref_n);
    CHECK(est.size() == c.est_n);
    const Association a = AssociateTimestamps(ref.stamps, est.stamps);
    CHECK(a.ref_index.size() == c.pairs);
    // Every pair is the nearest reference stamp and within 0.01 s.
    for (size_t k = 0; k < a.ref_index.size(); k += 97) {
      const double ts = est.stamps[a.est_index[k]];
      const double d = std::abs(ref.stamps[a.ref_index[k]] - ts);
      CHECK(d <= 0.01);
      double nearest = 1e300;
      for (double s : ref.stamps) nearest = std::min(nearest, std::abs(s - ts));
      CHECK(d == nearest);
    }
    AteOptions opt;
    AteResult r;
    REQUIRE(ComputeAte(est, ref, opt, &r).ok());
    CHECK(r.pairs == int(c.pairs));
    CHECK(r.max_pairs == int(c.est_n));
    MESSAGE(std::string(c.est), ": Sim(3) ATE-RMSE ", r.stats.rmse, " m over ", r.pairs, " pairs, scale ",
            r.alignment.scale);
    CHECK(r.stats.rmse < 0.5);  // sanity: both are decent SLAM results on a desk-sized scene
    // A 1 s offset moves everything out of the 0.01 s window except for a few coincidences; 100 s: none.
    opt.est_offset = 100.0;
    CHECK(!ComputeAte(est, ref, opt, &r).ok());
  }
  // The estimate is the long side only when strictly longer (evo's tie rule).
  const Association a = AssociateTimestamps({0.0, 1.0, 2.0}, {0.004, 1.0, 5.0});
  CHECK(a.ref_index == std::vector<int>{0, 1});
  CHECK(a.est_index == std::vector<int>{0, 1});
}

TEST_CASE("eval: bad trajectory input gives a clear error") {
  const fs::path dir = sure::test::tmp_dir("eval_bad");
  Trajectory t;
  Status st = ReadTumTrajectory((dir / "missing.txt").string(), &t);
  CHECK(!st.ok());
  CHECK(st.message().find("missing.txt") != std::string::npos);
  std::ofstream(dir / "short.txt") << "# c\n1.0 0 0 0 0 0 0 1\n2.0 0 0 0 0 0 1\n";
  st = ReadTumTrajectory((dir / "short.txt").string(), &t);
  CHECK(st.message().find("short.txt:3: expected 8 numbers") != std::string::npos);
  std::ofstream(dir / "nan.txt") << "1.0 0 nan 0 0 0 0 1\n";
  st = ReadTumTrajectory((dir / "nan.txt").string(), &t);
  CHECK(st.message().find("non-finite") != std::string::npos);
  std::ofstream(dir / "word.txt") << "1 0 0 0 1 0 0 0 1 0 zero 0\n";
  st = ReadKittiTrajectory((dir / "word.txt").string(), &t);
  CHECK(st.message().find("'zero' is not a number") != std::string::npos);
  std::ofstream(dir / "zeroq.txt") << "1.0 0 0 0 0 0 0 0\n";
  CHECK(ReadTumTrajectory((dir / "zeroq.txt").string(), &t).message().find("zero quaternion") !=
        std::string::npos);
  std::ofstream(dir / "empty.txt") << "# nothing\n";
  CHECK(!ReadTumTrajectory((dir / "empty.txt").string(), &t).ok());
  Trajectory a, b;
  a.poses.resize(3);
  b.poses.resize(4);
  AteResult r;
  CHECK(ComputeAte(a, b, AteOptions{}, &r).message().find("same length") != std::string::npos);
}

namespace {

// Three orthogonal 1 m planes (a room corner) sampled every 1 cm: ICP is fully constrained.
std::vector<Eigen::Vector3d> corner_cloud() {
  std::vector<Eigen::Vector3d> pts;
  for (int a = 0; a < 100; ++a)
    for (int b = 0; b < 100; ++b) {
      const double u = 0.01 * a + 0.005, v = 0.01 * b + 0.005;
      pts.emplace_back(u, v, 0.0);
      pts.emplace_back(u, 0.0, v);
      pts.emplace_back(0.0, u, v);
    }
  return pts;
}

}  // namespace

TEST_CASE("eval: k-d tree nearest neighbours equal brute force") {
  std::mt19937 rng(8);
  std::uniform_real_distribution<double> u(-1, 1);
  std::vector<Eigen::Vector3d> pts(2000);
  for (auto& p : pts) p = Eigen::Vector3d(u(rng), u(rng), u(rng));
  const KdTree3 tree(pts);
  for (int q = 0; q < 200; ++q) {
    const Eigen::Vector3d x(u(rng), u(rng), u(rng));
    double best = 1e300;
    for (const auto& p : pts) best = std::min(best, (p - x).squaredNorm());
    double d2;
    const int k = tree.Nearest(x, &d2);
    REQUIRE(k >= 0);
    CHECK(d2 == best);
    CHECK((pts[k] - x).squaredNorm() == best);
  }
  CHECK(tree.Nearest(Eigen::Vector3d(5, 5, 5), nullptr, 0.1) == -1);  // nothing within the radius
  const std::vector<Eigen::Vector3d> none;
  CHECK(KdTree3(none).Nearest(Eigen::Vector3d::Zero(), nullptr) == -1);
}

TEST_CASE("eval: voxel down-sampling averages the points of each cell") {
  const std::vector<Eigen::Vector3d> pts = {{0, 0, 0}, {0.001, 0, 0}, {0.002, 0.001, 0}, {1, 1, 1}};
  const std::vector<Eigen::Vector3d> d = VoxelDownsample(pts, 0.0078125);
  REQUIRE(d.size() == 2);
  CHECK((d[0] - Eigen::Vector3d(0.001, 1.0 / 3 * 0.001, 0)).norm() < 1e-12);
  CHECK(VoxelDownsample(corner_cloud(), 0.02).size() < corner_cloud().size() / 3);
}

TEST_CASE(
    "eval: reconstruction metrics — identity, a shift undone by ICP, outliers, Sim(3) on correspondences") {
  const std::vector<Eigen::Vector3d> gt = corner_cloud();
  ReconEvalConfig cfg;
  ReconMetrics m;
  REQUIRE(EvaluateReconstruction(gt, gt, cfg, &m).ok());
  CHECK(m.acc < 1e-12);
  CHECK(m.comp < 1e-12);
  CHECK(m.f1 == doctest::Approx(100.0));
  // Shift by 3 cm along the diagonal: without ICP Acc ≈ 3 cm / sqrt(3)·… > 1 cm; ICP removes it.
  std::vector<Eigen::Vector3d> shifted = gt;
  for (auto& p : shifted) p += Eigen::Vector3d(0.03, -0.02, 0.01);
  ReconEvalConfig no_icp = cfg;
  no_icp.icp = false;
  REQUIRE(EvaluateReconstruction(shifted, gt, no_icp, &m).ok());
  const double acc_no_icp = m.acc;
  CHECK(acc_no_icp > 0.01);
  REQUIRE(EvaluateReconstruction(shifted, gt, cfg, &m).ok());
  MESSAGE("recon: acc ", acc_no_icp, " without ICP, ", m.acc, " after ", m.icp_iterations, " ICP iterations");
  // Point-to-point ICP on regularly sampled planes converges slowly along them (as Open3D's): within its 20
  // iterations it removes most, not all, of the shift.
  CHECK(m.acc < 0.5 * acc_no_icp);
  CHECK(m.comp < 0.5 * acc_no_icp);
  CHECK((m.icp_gt_T_pred.translation() + Eigen::Vector3d(0.03, -0.02, 0.01)).norm() < 0.5 * 0.0374);
  // 10 % far outliers: precision drops by about 10 points, recall stays, Acc grows.
  std::vector<Eigen::Vector3d> noisy = gt;
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(2, 3);
  for (size_t k = 0; k < gt.size() / 10; ++k) noisy.emplace_back(u(rng), u(rng), u(rng));
  REQUIRE(EvaluateReconstruction(noisy, gt, no_icp, &m).ok());
  CHECK(m.recall == doctest::Approx(100.0));
  CHECK(m.precision < 95.0);
  CHECK(m.precision > 85.0);
  CHECK(m.f1 == doctest::Approx(2 * m.precision * m.recall / (m.precision + m.recall)));
  CHECK(m.chamfer == doctest::Approx(0.5 * (m.acc + m.comp)));
  // Step 1: a similarity between paired points.
  std::vector<Eigen::Vector3d> scaled;
  const Eigen::Matrix3d R = so3_exp(Eigen::Vector3d(0.1, 0.2, -0.3));
  for (const auto& p : gt) scaled.push_back(0.5 * (R * p) + Eigen::Vector3d(1, 2, 3));
  UmeyamaResult S;
  REQUIRE(AlignPixelCorrespondences(scaled, gt, &S).ok());
  CHECK(S.scale == doctest::Approx(2.0).epsilon(1e-12));
  CHECK(!EvaluateReconstruction({}, gt, cfg, &m).ok());

  if (!fs::exists(sure::test::bin_dir() / "suremap")) return;
  const fs::path dir = sure::test::tmp_dir("eval_recon_cli");
  PointCloud a, b;
  a.points = shifted;
  b.points = gt;
  REQUIRE(WritePly((dir / "pred.ply").string(), a).ok());
  REQUIRE(WritePly((dir / "gt.ply").string(), b).ok());
  std::string out;
  REQUIRE(run_cli("eval recon --pred " + (dir / "pred.ply").string() + " --gt " + (dir / "gt.ply").string() +
                      " --threshold 0.05 --json",
                  &out) == 0);
  CAPTURE(out);
  CHECK(json_number(out, "acc") < 0.5 * acc_no_icp);
  CHECK(json_number(out, "f1") > 99.0);
  for (const char* key : {"comp", "chamfer", "precision", "recall"})
    CHECK(std::isfinite(json_number(out, key)));
  CHECK(run_cli("eval recon --pred /nonexistent.ply --gt " + (dir / "gt.ply").string(), &out) == 2);
  CHECK(run_cli("eval recon --help", &out) == 0);
}
