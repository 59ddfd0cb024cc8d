// Where the online runner's frames come from (online/runner.h). A FrameSource turns its input into streamed
// predictions, frame by frame, and says how it answers the corrector's keyframe-window requests:
//
// clang-format off
//   source                     frames from                     windows
//   BackboneSource (run)       LingBot-Map streaming session   full-attention window inference, run by the
//                                                              runner's worker thread (WindowMode::worker)
//   PredictionsSource          a predictions folder            the folder's own windows, delivered when their
//     (correct)                                                last frame has been streamed (none requested)
//   DemoSource (demo)          the simulated model on the      simulated window predictions, computed on the
//                              procedural room                 streaming thread L frames after the request
//                                                              (WindowMode::deferred: a worker's latency)
// clang-format on
//
// A live camera is the BackboneSource on a y4m stream from stdin (frame_reader.h); the runner (corrector,
// window queue, loop verification, outputs, progress, report) does not change.
#pragma once

#include <functional>
#include <string>
#include <vector>

#include "apps/suremap/common/stream_frame.h"
#include "runtime/format/status.h"
#include "surecore/io/trajectory_io.h"

namespace sure::app {

// One frame as the source delivers it.
struct SourceFrame {
  int index = 0;         // the frame's number: output file names and trajectory stamps
  double source_ms = 0;  // what producing it cost (backbone / file reading / simulation) [ms]
  StreamFrame frame;     //
};

// A window the runner wants predicted: a corrector keyframe window (scale recalibration, §5) or a
// loop-verification window over frames around both ends of a loop candidate (i, j) (§6).
struct WindowRequest {
  std::vector<int> frames;       // stream positions, ascending
  int loop_i = -1, loop_j = -1;  // the loop candidate; −1: a scale window
  bool is_loop() const { return loop_i >= 0; }
};

// The prediction of one window; may run on the runner's worker thread, so it owns its inputs and never
// touches the source. An empty prediction (fewer than 2 frames) is ignored.
using WindowTask = std::function<Status(WindowPrediction*)>;

enum class WindowMode {
  none,      // the corrector's requests are not answered (the source may deliver its own windows)
  worker,    // PrepareWindow's task runs on the runner's worker thread; applied when done
  deferred,  // the task runs on the streaming thread window_latency() frames after the request
};

class FrameSource {
 public:
  virtual ~FrameSource() = default;

  virtual int frames() const = 0;    // frames the source will deliver; <= 0 when unknown (a live stream)
  virtual int consumed() const = 0;  // inputs read so far (progress)
  virtual int width() const = 0;
  virtual int height() const = 0;
  virtual std::string uncertainty_source() const = 0;  // report.json "uncertainty_source"
  virtual std::string input() const = 0;               // report.json "input": the model / folder / "built-in"
  // report.json "source": the source's own settings and figures (a JSON object).
  virtual std::string DescribeJson() const = 0;

  // A failed status of Next or DeliveredWindows: whether the input was at fault (bad file: exit code 2)
  // rather than the running (exit code 1).
  virtual bool input_fault() const { return true; }

  // Reads the next input and appends the frames it yields (a backbone emits its first scale frames at
  // once); *done once the input is exhausted and every frame has been delivered.
  virtual Status Next(std::vector<SourceFrame>* out, bool* done) = 0;

  // After Next reported *done: the input ended early with this error (a malformed stream); the frames
  // before it were delivered and their outputs are kept.
  virtual Status end_status() const { return Status::Ok(); }
  // A stop was asked for (SIGINT / SIGTERM): the next Next delivers the frames still held and reports done.
  virtual void RequestStop() {}

  // Windows.
  virtual WindowMode window_mode() const { return WindowMode::none; }
  virtual int window_latency() const { return 0; }  // WindowMode::deferred: frames from request to result
  virtual bool runs_loop_windows() const { return false; }
  // On the streaming thread, when the runner starts the request: gathers its inputs.
  virtual WindowTask PrepareWindow(const WindowRequest&) { return nullptr; }
  // Windows the source itself delivers once stream position `k` has been streamed.
  virtual Status DeliveredWindows(int /*k*/, std::vector<WindowPrediction>* /*out*/) { return Status::Ok(); }
  // Inputs kept for future windows of frames before `before`: those with !keep(frame) may be dropped.
  virtual void Release(int /*before*/, const std::function<bool(int)>& /*keep*/) {}

  // Exact poses known to the source itself (the simulated demo), stamps = frame indices; nullptr when none.
  virtual const core::Trajectory* ground_truth() const { return nullptr; }
};

}  // namespace sure::app
