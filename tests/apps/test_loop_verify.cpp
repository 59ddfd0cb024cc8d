// suremap run --loop-closure end to end on real 7-Scenes frames that revisit (frames 150–210 and 620–690 of the
// shared copy, every 4th: the second pass sees the first's place again), with the golden tiny model (random
// weights: its depths and poses are not the scene's). Both --loop-verify paths run the corrector's
// verification (features → Sim(3) RANSAC → Sim(3) ICP for icp, the window measurement for window, VerifyLoop
// for both); the test checks that retrieval finds ground-truth revisits and that no accepted loop joins two
// frames that do not see the same place (camera centres < 0.3 m apart, optical axes < 20°, ground truth).
#include <doctest/doctest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include "tests/apps/app_runner.h"
#include "tests/apps/tiny_model.h"
#include "tests/seven_scenes.h"

namespace fs = std::filesystem;
using namespace sure::test;

namespace {

const char* kOpts =
    " --width 224 --scale-frames 2 --window 3 --keyframe-interval 2 --threads 2"
    " --kf-interval 2 --kf-window-size 6 --kf-window-every 3";

std::vector<int> FrameIds() {
  std::vector<int> ids;
  for (int f = 150; f <= 210; f += 4) ids.push_back(f);
  for (int f = 620; f <= 690; f += 4) ids.push_back(f);
  return ids;
}

fs::path RevisitFrames(const std::vector<int>& ids) {
  const fs::path dir = tmp_dir("apps_loop_verify/frames");
  for (size_t k = 0; k < ids.size(); ++k) {
    char to[32];
    std::snprintf(to, sizeof to, "%06zu.jpg", k);
    fs::copy_file(seven_scenes::FramePath(ids[k], "color.jpg"), dir / to,
                  fs::copy_options::overwrite_existing);
  }
  return dir;
}

bool SamePlace(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b) {
  return (a.translation() - b.translation()).norm() < 0.3 &&
         a.linear().col(2).dot(b.linear().col(2)) > std::cos(20.0 * M_PI / 180.0);
}

}  // namespace

TEST_CASE(
    "run --loop-verify: real 7-Scenes revisits, tiny model: revisits retrieved, no wrong loop accepted") {
  if (!have_shared("golden/lingbot-tiny-a") || !have_shared(seven_scenes::kDir + "/frame-000690.color.jpg"))
    return;
  const std::vector<int> ids = FrameIds();
  std::vector<Eigen::Isometry3d> gt(ids.size());
  for (size_t k = 0; k < ids.size(); ++k)
    REQUIRE(seven_scenes::ReadPose(seven_scenes::FramePath(ids[k], "pose.txt"), &gt[k]));
  const fs::path model = tiny_model(), frames = RevisitFrames(ids);
  for (const char* verify : {"icp", "window"}) {
    CAPTURE(std::string(verify));
    const fs::path out = tmp_dir("apps_loop_verify") / verify;
    fs::remove_all(out);
    const AppRun r =
        run_suremap("run --json --quiet --loop-closure --loop-verify " + std::string(verify) + " --model " +
                        model.string() + " --images " + frames.string() + " --out " + out.string() + kOpts,
                    tmp_dir("apps_loop_verify") / (std::string("run_") + verify));
    INFO("stderr: " << r.err);
    REQUIRE(r.exit_code == 0);
    sure::JsonValue v;
    REQUIRE(sure::json_parse(r.out, &v).ok());
    const sure::JsonValue* list = v.find("loop_list");
    REQUIRE(list);
    int revisits = 0, accepted = 0;
    for (const sure::JsonValue& l : list->items()) {
      const int i = static_cast<int>(json_number(l, "i")), j = static_cast<int>(json_number(l, "j"));
      REQUIRE(i >= 0);
      REQUIRE(j < static_cast<int>(ids.size()));
      const bool same = SamePlace(gt[i], gt[j]);
      revisits += same;
      const std::string why = l.find("reason")->as_string();
      CAPTURE(why);
      CHECK(why != "pending");
      if (!l.find("accepted")->as_bool()) continue;
      ++accepted;
      CHECK_MESSAGE(same, "accepted loop " << ids[i] << " <- " << ids[j] << " joins different places");
    }
    MESSAGE(std::string(verify) << ": " << list->items().size() << " candidates, " << revisits
                                << " ground-truth revisits, " << accepted << " accepted");
    CHECK(revisits > 0);
    CHECK(accepted == json_number(v, "loops"));
  }
}
