// report.json of `run`, `correct` and `demo`: one schema, built in one place (ReportJson) from what the
// online runner measured. Every key is always present, in this order (null where it does not apply, e.g.
// the ATE keys without ground truth); docs/io.md documents the schema and tests/apps checks that the three
// commands' reports share it.
//
//   command, version        "run" | "correct" | "demo", SURE_VERSION
//   input                   the model file, the predictions folder or "built-in scene"
//   frames, width, height   frames streamed, their size
//   uncertainty_source      where σ came from
//   source                  {...} the frame source's own settings (run: model options, session bytes;
//                           correct: windows given; demo: seed)
//   windows_run             keyframe windows applied to the scale recalibration
//   scale_anchors, gn_edges_run, gn_edges_accepted
//   loop_closure            how loops were retrieved and verified ("off" without --loop-closure)
//   loops, loop_candidates  accepted loops, candidates; loop_list [{i, j, similarity, accepted, reason,
//                           inliers, rmse}] (i, j as frame indices)
//   ate_pairs, ate_raw_sim3, ate_gn_sim3, ate_scale_sim3, ate_sim3, ate_reduction, ate_stages_sim3
//                           {raw, gn_only, scale_only, full}: Sim(3) ATE-RMSE per stage, frame 0 excluded,
//                           against --gt (demo: the exact poses)
//   seconds, fps, source_ms_per_frame (backbone / file reading / simulation), correction_ms_per_frame,
//   correction_overhead (correction / source time), peak_rss_bytes
//   pipeline                {frames, keyframes, gn_edges_run, gn_edges_accepted, scale_anchors,
//                           map_points, windows: [...]}
//   per_frame               "frames.jsonl": the file of per-frame timings, one JSON object a line (report.json
//                           only, not the --json summary)
#pragma once

#include <string>
#include <vector>

#include "apps/suremap/common/cli_util.h"

namespace sure::app {

struct RunReport {
  std::string command, input, uncertainty_source, loop_closure, out_dir;
  std::string source_json = "{}", pipeline_json = "{}", loop_list_json = "[]";  // encoded JSON values
  int frames = 0, width = 0, height = 0;
  int windows_run = 0, scale_anchors = 0, gn_edges_run = 0, gn_edges_accepted = 0;
  int loops = 0, loop_candidates = 0;
  bool has_ate = false;
  StageAte ate_raw, ate_gn, ate_scale, ate_full;
  double seconds = 0;
  double source_ms_total = 0, correction_ms_total = 0;  // over every frame
  long long peak_rss_bytes = 0;
};

// The report as JSON; with_per_frame adds the per_frame key (report.json) — without it, the summary printed
// by --json.
std::string ReportJson(const RunReport& r, bool with_per_frame);
// The human summary on stdout.
void PrintReport(const RunReport& r);

}  // namespace sure::app
