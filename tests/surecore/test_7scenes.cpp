// Real data: 7-Scenes (700 frames, ground-truth depth and poses) with simulated streaming-model errors; each
// self-correction stage must lower the Sim(3)-aligned ATE. The pipeline lives in sevenscenes_sim.h so a loop
// closure stage can be appended to the same run.
#include <doctest/doctest.h>

#include <chrono>
#include <cstdio>

#include "tests/surecore/sevenscenes_sim.h"
#include "tests/test_support.h"

TEST_CASE("7-Scenes: GN and scale recalibration each lower the ATE of a simulated stream") {
  if (!sure::test::have_shared("data/7scenes-700")) return;
  const auto t0 = std::chrono::steady_clock::now();
  sure::test::SevenScenesData data;
  std::string error;
  REQUIRE_MESSAGE(sure::test::LoadSevenScenes((sure::test::shared_dir() / "data/7scenes-700").string(), 700,
                                              1, 4, &data, &error),
                  error);
  REQUIRE(data.gt.size() == 700);
  CHECK(data.w == 160);
  CHECK(data.h == 120);
  const auto t1 = std::chrono::steady_clock::now();
  const sure::test::SimulatedRun run = sure::test::RunSimulatedPipeline(data);
  const auto t2 = std::chrono::steady_clock::now();
  std::printf("7-Scenes simulated stream, %zu frames at %dx%d (load %.1f s, pipeline %.1f s)\n",
              data.gt.size(), data.w, data.h, std::chrono::duration<double>(t1 - t0).count(),
              std::chrono::duration<double>(t2 - t1).count());
  std::printf("  GN edges accepted %d / %d, windows accepted %d / %d\n", run.gn_accepted, run.gn_run,
              run.windows_accepted, run.windows);
  std::printf("  stage                     ATE-RMSE [m]  (Sim3, frame 0 excluded)\n");
  std::printf("  raw                       %.4f\n", run.ate_raw);
  std::printf("  + GN                      %.4f  (%.1f %%)\n", run.ate_gn,
              100 * (run.ate_gn / run.ate_raw - 1));
  std::printf("  + scale recalibration     %.4f  (%.1f %%)\n", run.ate_scale,
              100 * (run.ate_scale / run.ate_gn - 1));
  CHECK(run.gn_accepted > run.gn_run / 2);
  CHECK(run.windows_accepted > run.windows / 2);
  CHECK(run.ate_gn < run.ate_raw);
  CHECK(run.ate_scale < run.ate_gn);
  for (const auto& T : run.gn_scale) REQUIRE(T.matrix().allFinite());
}
