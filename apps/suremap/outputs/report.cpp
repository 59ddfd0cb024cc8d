#include "apps/suremap/outputs/report.h"

#include <cmath>
#include <cstdio>

#include "apps/suremap/common/json_builder.h"

namespace sure::app {

namespace {

double Rmse(const RunReport& r, const StageAte& a) {
  return r.has_ate ? a.rmse : NAN;
}

void AteJson(const RunReport& r, Json* j) {
  const double raw = Rmse(r, r.ate_raw), full = Rmse(r, r.ate_full);
  j->num("ate_pairs", r.has_ate ? r.ate_full.pairs : NAN)
      .num("ate_raw_sim3", raw)
      .num("ate_gn_sim3", Rmse(r, r.ate_gn))
      .num("ate_scale_sim3", Rmse(r, r.ate_scale))
      .num("ate_sim3", full)
      .num("ate_reduction", !r.has_ate ? NAN
                            : raw > 0  ? 1.0 - full / raw
                                       : 0.0);
  j->raw("ate_stages_sim3", !r.has_ate ? "null"
                                       : Json()
                                             .num("raw", raw)
                                             .num("gn_only", Rmse(r, r.ate_gn))
                                             .num("scale_only", Rmse(r, r.ate_scale))
                                             .num("full", full)
                                             .done());
}

}  // namespace

std::string ReportJson(const RunReport& r, bool with_per_frame) {
  const int n = std::max(1, r.frames);
  const double src = r.source_ms_total, cor = r.correction_ms_total;
  Json j;
  j.str("command", r.command).str("version", SURE_VERSION).str("input", r.input);
  j.integer("frames", r.frames).integer("width", r.width).integer("height", r.height);
  j.str("uncertainty_source", r.uncertainty_source).raw("source", r.source_json);
  j.integer("windows_run", r.windows_run).integer("scale_anchors", r.scale_anchors);
  j.integer("gn_edges_run", r.gn_edges_run).integer("gn_edges_accepted", r.gn_edges_accepted);
  j.str("loop_closure", r.loop_closure).integer("loops", r.loops);
  j.integer("loop_candidates", r.loop_candidates).raw("loop_list", r.loop_list_json);
  AteJson(r, &j);
  j.num("seconds", r.seconds).num("fps", r.frames / std::max(r.seconds, 1e-9));
  j.num("source_ms_per_frame", src / n).num("correction_ms_per_frame", cor / n);
  j.num("correction_overhead", src > 0 ? cor / src : 0.0).integer("peak_rss_bytes", r.peak_rss_bytes);
  j.raw("pipeline", r.pipeline_json);
  if (with_per_frame) j.str("per_frame", "frames.jsonl");
  return j.done();
}

void PrintReport(const RunReport& r) {
  const int n = std::max(1, r.frames);
  const double src = r.source_ms_total, cor = r.correction_ms_total;
  std::printf("%s: %d frames (%dx%d) in %.1f s (%.2f fps); uncertainty: %s\n", r.command.c_str(), r.frames,
              r.width, r.height, r.seconds, r.frames / std::max(r.seconds, 1e-9),
              r.uncertainty_source.c_str());
  std::printf("  %d of %d GN edges accepted; %d windows -> %d scale anchors\n", r.gn_edges_accepted,
              r.gn_edges_run, r.windows_run, r.scale_anchors);
  if (r.loop_closure != "off")
    std::printf("  loop closure (%s): %d of %d candidates accepted\n", r.loop_closure.c_str(), r.loops,
                r.loop_candidates);
  if (r.has_ate) {
    std::printf("  ATE-RMSE (Sim(3), frame 0 excluded, %d poses):\n", r.ate_full.pairs);
    const std::pair<const char*, const StageAte*> rows[] = {
        {"raw stream", &r.ate_raw},
        {"+ uncertainty-weighted GN only", &r.ate_gn},
        {"+ window scale recalibration only", &r.ate_scale},
        {"full SURE-Map", &r.ate_full}};
    for (const auto& [name, a] : rows) std::printf("    %-34s %.4f m\n", name, a->rmse);
    if (r.ate_raw.rmse > 0)
      std::printf("    (%.0f %% lower than raw)\n", 100.0 * (1.0 - r.ate_full.rmse / r.ate_raw.rmse));
  }
  std::printf("  source %.1f ms/frame, correction %.2f ms/frame (%.1f %% overhead); outputs in %s\n", src / n,
              cor / n, src > 0 ? 100.0 * cor / src : 0.0, r.out_dir.c_str());
  std::printf("  report: %s/report.html\n", r.out_dir.c_str());
}

}  // namespace sure::app
