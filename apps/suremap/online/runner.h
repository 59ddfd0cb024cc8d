// The online SURE-Map runner: the one frame loop of `run`, `correct` and `demo`. A FrameSource
// (frame_source.h) delivers frames; the runner owns everything after it:
//
//   for every frame of the source:
//     Correct      Pipeline::Push (the surecore Corrector: GN per edge §4, keyframes §5, loop retrieval §6)
//     Request      a due keyframe window and the loop-verification windows -> the window queue
//     ApplyWindows finished windows -> scale recalibration (AddWindow) or loop measurements (§6)
//     Release      tell the source which retained inputs no window will need any more
//     Write        depth / uncertainty PNGs; every `checkpoint_every` frames a checkpoint of the files
//                  written as the stream goes (outputs/stream_files.h: trajectories, frames.jsonl)
//   at the end: wait for the queued windows, write the trajectories and the map, build the report.
//
// The runner keeps nothing per frame: the stamps as runs (FrameStamps), the timings in frames.jsonl, totals in
// the report; with PipelineOptions::spill_chain the corrector's settled poses wait on disk.
//
// SIGINT / SIGTERM (apps/signals.h, cooperative while a run lasts): the source delivers what it still holds,
// the windows not started are dropped, and the run ends as at the end of its input (report.json
// source.stopped "signal"). A source whose input turned out malformed mid-stream (end_status) is finished the
// same way; its error is then returned (exit code 2) with every output written for the good frames.
//
// The window queue is FIFO with one job running at a time: on the worker thread (WindowMode::worker, the
// backbone's full-attention windows) or on the streaming thread `latency` frames after the request
// (WindowMode::deferred, the simulated demo). Loop-verification windows are at most kMaxLoopJobs waiting and
// one per keyframe (its best candidate), so they cannot starve the scale windows.
#pragma once

#include <deque>
#include <future>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "apps/command.h"
#include "apps/suremap/online/frame_source.h"
#include "apps/suremap/online/pipeline.h"
#include "apps/suremap/online/progress.h"
#include "apps/suremap/outputs/outputs.h"
#include "apps/suremap/outputs/report.h"
#include "apps/suremap/outputs/report_html.h"
#include "apps/suremap/outputs/stream_files.h"

namespace sure::app {

struct RunnerOptions {
  const char* command = "";          // "run", "correct", "demo": report.json "command", messages
  PipelineOptions pipeline;          // the corrector's configuration and whether a map is built
  std::string loop_closure = "off";  // report.json "loop_closure": how loops are retrieved and verified
  bool save_depth = false, save_uncertainty = false;
  int checkpoint_every = 50;             // a checkpoint of the streamed files every N frames
  const core::Trajectory* gt = nullptr;  // --gt (TUM, stamps = frame indices), else the source's own
  std::string gt_name = "--gt";          // names the ground truth in errors
  std::vector<double> gt_stamps;         // each stream position's stamp for the --gt association (empty:
                                         // the frame index)
  bool quiet = false;                    // no progress on stderr
};

// The output flags every online command shares: --quiet, --save-depth, --save-uncertainty, --no-map.
void ReadOutputFlags(cli::Args& args, RunnerOptions* ro);
// The loop-retrieval flags of `run` and `correct`: --loop-min-similarity, --loop-min-gap. The usage error, or
// "" when both are valid.
std::string ReadLoopRetrievalFlags(cli::Args& args, core::RetrievalConfig* retrieval);

// Runs `source` through an OnlineRunner and prints the report (--json: the summary JSON, else the human
// summary after `header` when given); returns the exit code (0, 1 on a failure while running, 2 on bad
// input).
int RunOnline(const RunnerOptions& ro, FrameSource* source, OutputDir* out, bool json,
              const std::string& header = "");

class OnlineRunner {
 public:
  static constexpr long kMaxLoopJobs = 8;  // loop-verification windows waiting at most

  OnlineRunner(const RunnerOptions& opt, FrameSource* source, OutputDir* out);
  ~OnlineRunner();

  // Streams the whole source and writes every output; the report is then available. A failed status:
  // *bad_input says whether the input was at fault (exit code 2) rather than the run (exit code 1).
  Status Run(bool* bad_input);
  const RunReport& report() const { return report_; }

 private:
  struct Job {
    WindowRequest request;
    int due = 0;                                              // WindowMode::deferred: apply at this frame
    std::future<std::pair<Status, WindowPrediction>> result;  // WindowMode::worker, once started
  };

  Status Frame(SourceFrame& sf);
  void Request(const core::FrameReport& rep, int k);
  void RequestLoops(const std::vector<core::LoopCandidate>& candidates);
  Status ApplyWindows(int k, bool wait_all);
  Status ApplyJob(const WindowRequest& request, const std::pair<Status, WindowPrediction>& r, int k);
  void StartFront();
  void DropWaitingJobs();
  void ApplyLoopWindow(const WindowRequest& req, const std::pair<Status, WindowPrediction>& r);
  void Release(const core::FrameReport& rep, int index);
  Status WriteFrame(const SourceFrame& sf, int k);
  Status Finish(double seconds);
  Status WriteHtml(const core::Trajectory* gt);
  PoseRange Poses(core::Stage s) const;
  Status ChainStatus() const;  // the corrector's spill file (PipelineOptions::spill_chain) as a run error
  std::vector<double> GtStamps() const;

  RunnerOptions opt_;
  FrameSource* source_;
  OutputDir* out_;
  Pipeline pipe_;
  Progress progress_;
  std::deque<Job> jobs_;        // front = running (one at a time), the others waiting
  std::vector<int> keyframes_;  // the latest fixed and midpoint keyframes, ascending (image retention)
  FrameStamps stamps_;          // frame index of every stream position
  double source_ms_total_ = 0, correction_ms_total_ = 0;
  StreamFiles files_;
  int windows_run_ = 0;
  bool input_fault_ = false;  // the last failed status came from the source's input
  bool stopped_ = false;      // a signal asked the run to stop
  RunReport report_;
  ReportThumbnails thumbs_;  // a few frames' depth and σ for report.html
};

}  // namespace sure::app
