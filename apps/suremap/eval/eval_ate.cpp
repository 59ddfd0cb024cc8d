// suremap eval ate: ATE of an estimated trajectory against a reference, as evo computes it (surecore/eval).
#include "surecore/eval/eval_ate.h"

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>

#include "apps/command.h"

namespace {

constexpr const char* kUsage =
    "usage: suremap eval ate --est FILE --ref FILE [--format tum|kitti] [--align sim3|se3|none]\n"
    "                        [--skip-first] [--max-diff S] [--offset S] [--json]\n"
    "\n"
    "Absolute trajectory error (translation, metres) of --est against --ref, computed as evo does:\n"
    "Umeyama alignment of the positions (sim3 = evo -as, se3 = evo -a, none), then RMSE, mean, median, std,\n"
    "min, max and SSE of the position errors. TUM files are associated by timestamp like evo (nearest stamp "
    "of\n"
    "the longer trajectory within --max-diff, default 0.01 s; --offset is added to the estimate's stamps);\n"
    "KITTI files must have the same number of poses. --skip-first drops the first pair (frame 0).\n"
    "  --format   tum (default) or kitti\n"
    "  --align    sim3 (default), se3 or none\n"
    "  --json     print one JSON object (rmse, mean, median, std, min, max, sse, pairs, max_pairs, scale)\n";

int run(int argc, char** argv) {
  sure::cli::Args args(argc, argv);
  if (args.flag("help") || args.flag("h")) {
    std::fputs(kUsage, stdout);
    return 0;
  }
  const std::string est_path = args.get("est"), ref_path = args.get("ref");
  const std::string format_name = args.get("format", "tum"), align_name = args.get("align", "sim3");
  const std::string max_diff_s = args.get("max-diff", "0.01"), offset_s = args.get("offset", "0");
  const bool json = args.flag("json");
  sure::core::AteOptions opt;
  opt.skip_first = args.flag("skip-first");
  auto usage_error = [](const std::string& msg) {
    std::fprintf(stderr, "suremap eval ate: %s (see --help)\n", msg.c_str());
    return 2;
  };
  if (const std::string left = args.leftover(); !left.empty()) return usage_error(left);
  if (est_path.empty() || ref_path.empty()) return usage_error("--est and --ref are required");
  sure::core::TrajectoryFormat format;
  if (auto st = sure::core::ParseTrajectoryFormat(format_name, &format); !st.ok())
    return usage_error(st.message());
  if (auto st = sure::core::ParseAlignment(align_name, &opt.align); !st.ok())
    return usage_error(st.message());
  char* end = nullptr;
  opt.max_diff = std::strtod(max_diff_s.c_str(), &end);
  if (*end != '\0' || !(opt.max_diff >= 0))
    return usage_error("--max-diff expects a non-negative number of seconds");
  opt.est_offset = std::strtod(offset_s.c_str(), &end);
  if (*end != '\0' || !std::isfinite(opt.est_offset))
    return usage_error("--offset expects a number of seconds");

  sure::core::Trajectory est, ref;
  for (auto [path, traj] : {std::pair{&est_path, &est}, std::pair{&ref_path, &ref}})
    if (auto st = sure::core::ReadTrajectory(*path, format, traj); !st.ok()) {
      std::fprintf(stderr, "suremap eval ate: %s\n", st.message().c_str());
      return 2;
    }
  sure::core::AteResult r;
  if (auto st = sure::core::ComputeAte(est, ref, opt, &r); !st.ok()) {  // too few pairs, degenerate
    std::fprintf(stderr, "suremap eval ate: %s against %s: %s\n", est_path.c_str(), ref_path.c_str(),
                 st.message().c_str());
    return 2;
  }
  const auto& s = r.stats;
  if (json) {
    std::printf(
        "{\"rmse\": %.17g, \"mean\": %.17g, \"median\": %.17g, \"std\": %.17g, \"min\": %.17g, \"max\": "
        "%.17g, "
        "\"sse\": %.17g, \"pairs\": %d, \"max_pairs\": %d, \"scale\": %.17g, \"align\": \"%s\"}\n",
        s.rmse, s.mean, s.median, s.std, s.min, s.max, s.sse, r.pairs, r.max_pairs, r.alignment.scale,
        align_name.c_str());
  } else {
    std::printf("APE w.r.t. translation part (m), %s alignment, %d of %d pairs\n", align_name.c_str(),
                r.pairs, r.max_pairs);
    std::printf(
        "  rmse    %.7f\n  mean    %.7f\n  median  %.7f\n  std     %.7f\n  min     %.7f\n"
        "  max     %.7f\n  sse     %.7f\n  scale   %.7f\n",
        s.rmse, s.mean, s.median, s.std, s.min, s.max, s.sse, r.alignment.scale);
  }
  return 0;
}

const sure::cli::Command kCmd{"eval ate", "ATE (evo-exact) of a TUM/KITTI trajectory against a reference",
                              run};

}  // namespace
