// suremap demo: the whole SURE-Map correction on a built-in procedural scene, no files needed. A ray-cast
// room (demo_scene.h) is watched by a simulated streaming model with realistic errors (demo_stream.h); the
// frames go through the same OnlineRunner as `run` and `correct` (runner.h; surecore's Corrector: GN per
// edge, keyframes, window scale recalibration), keyframe-window predictions arrive a few frames after they
// are requested (as from the worker thread of `run`), and the ATE of each stage against the exact poses is
// printed.
#include <cstdio>
#include <filesystem>
#include <string>

#include "apps/command.h"
#include "apps/suremap/common/cli_util.h"
#include "apps/suremap/online/runner.h"
#include "apps/suremap/outputs/outputs.h"
#include "apps/suremap/sources/source_demo.h"
#include "surecore/io/atomic_file.h"

namespace sure::app {
namespace {

namespace fs = std::filesystem;

// Every entry of dir is one the online commands own (outputs.h: OwnedNames, their NAME.tmp.PID, the depth/
// and uncertainty/ folders).
bool OnlyOwnedEntries(const fs::path& dir) {
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(dir, ec)) {
    const std::string n = e.path().filename().string();
    bool owned = n == "depth" || n == "uncertainty";
    for (const std::string& o : OwnedNames()) owned = owned || n == o || n.rfind(o + ".tmp.", 0) == 0;
    if (!owned) return false;
  }
  return !ec;
}

// The first line of the demo's raw trajectory: frame 0 of the simulated stream, the same for every seed and
// length.
std::string DemoFirstRawLine() {
  const DemoScene scene{DemoSceneOptions{}};
  DemoStream stream(scene, DemoErrors{}, 0);
  StreamFrame f;
  DemoView view;
  stream.Next(&f, &view);
  return TumLine(0, f.world_T_cam);
}

// A demo's output folder, replaced without --overwrite: finished (report.json says "demo"), or interrupted
// by a second signal or a kill (no report.json, only owned entries, and trajectory_raw.tum empty or starting
// with the demo's frame 0, which a run or correct never writes).
bool PreviousDemo(const std::string& out_dir) {
  const fs::path dir(out_dir);
  std::error_code ec;
  if (fs::exists(dir / "report.json", ec)) return ReportCommand((dir / "report.json").string()) == "demo";
  if (!fs::is_regular_file(dir / "trajectory_raw.tum", ec) || !OnlyOwnedEntries(dir)) return false;
  std::string raw;
  if (!core::ReadFileToString((dir / "trajectory_raw.tum").string(), &raw, core::kMaxTextBytes).ok())
    return false;
  return raw.empty() || raw.substr(0, raw.find('\n') + 1) == DemoFirstRawLine();
}

constexpr const char* kHelp =
    "usage: suremap demo [--out DIR] [options]\n"
    "  Runs the SURE-Map correction on a built-in procedural scene (a textured room with furniture and one\n"
    "  moving box, ray-cast with exact depth, poses and flow) whose simulated streaming predictions carry\n"
    "  segment-wise scale drift, translation noise and the moving object's leak, and prints the ATE "
    "(Sim(3),\n"
    "  frame 0 excluded) of the raw stream and of each correction stage. No model or data files needed.\n"
    "  --out DIR             output folder (default ./suremap-demo; a previous demo's output is replaced)\n"
    "  --overwrite           write into a non-empty folder that is not a previous demo's output\n"
    "  --frames N            frames of the camera loop (default 360)\n"
    "  --seed S              random seed of the simulated model errors (default 7)\n"
    "  --window-latency L    frames between a window request and its result (default 3)\n"
    "  --save-depth          also write depth/%06d.png (16-bit, mm)\n"
    "  --save-uncertainty    also write uncertainty/%06d.png (colour-mapped sigma)\n"
    "  --no-map              skip points.ply\n"
    "  --json                print one JSON object (ate_raw_sim3, ate_sim3, per-stage figures) on stdout\n"
    "  --quiet               no progress on stderr\n";

int RunDemo(int argc, char** argv) {
  cli::Args args(argc, argv);
  if (args.flag("help")) {
    std::fputs(kHelp, stdout);
    return 0;
  }
  const std::string out_dir = args.get("out", "./suremap-demo");
  const bool overwrite = args.flag("overwrite"), json = args.flag("json");
  RunnerOptions ro;
  ro.command = "demo";
  ro.checkpoint_every = 50;
  ReadOutputFlags(args, &ro);
  DemoSceneOptions so;
  int seed = 0, latency = 0;
  if (!ParseInt(args.get("frames", "360"), 30, 100000, &so.frames))
    return UsageError("demo", "--frames must be an integer >= 30");
  if (!ParseInt(args.get("seed", "7"), 0, 1 << 30, &seed))
    return UsageError("demo", "--seed must be a non-negative integer");
  if (!ParseInt(args.get("window-latency", "3"), 0, 1000, &latency))
    return UsageError("demo", "--window-latency must be an integer >= 0");
  if (const std::string left = args.leftover(); !left.empty()) return UsageError("demo", left);

  OutputDir out;
  if (Status st = out.Open(out_dir, overwrite || PreviousDemo(out_dir)); !st.ok())
    return UsageError("demo", st.message());

  DemoSource source(so, DemoErrors{}, static_cast<uint32_t>(seed), latency);
  return RunOnline(
      ro, &source, &out, json,
      strformat("SURE-Map demo: a procedural room, simulated streaming model (GN fusion mu = %.2f)",
                ro.pipeline.cfg.gn.mu()));
}

const cli::Command kCmd{
    "demo", "SURE-Map on a built-in procedural scene: ATE raw vs corrected (no files needed)", RunDemo};

}  // namespace
}  // namespace sure::app
