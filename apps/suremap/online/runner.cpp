#include "apps/suremap/online/runner.h"

#include <algorithm>
#include <chrono>
#include <cstdio>

#include "apps/signals.h"
#include "apps/suremap/common/cli_util.h"
#include "apps/suremap/common/json_builder.h"
#include "runtime/format/json.h"

namespace sure::app {
namespace {

using Clock = std::chrono::steady_clock;
constexpr int kHtmlPoses = 4000;  // report.html plots at most about this many poses of each trajectory

double MsSince(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

// `object` (an encoded JSON object) with one more member at its end.
std::string WithMember(const std::string& object, const std::string& key, const std::string& value) {
  const std::string body = object.substr(1, object.size() - 2);
  return "{" + body + (body.empty() ? "" : ",") + json_quote(key) + ":" + value + "}";
}

// Frames of a loop-verification window: around the older end i (i − 2, i, i + 2) and before the newer end j
// (j − 4, j − 2, j; j is the latest frame streamed), ascending, unique, inside [0, j].
std::vector<int> LoopWindowFrames(int i, int j) {
  std::vector<int> ids;
  for (int id : {i - 2, i, i + 2, j - 4, j - 2, j})
    if (id >= 0 && id <= j) ids.push_back(id);
  std::sort(ids.begin(), ids.end());
  ids.erase(std::unique(ids.begin(), ids.end()), ids.end());
  return ids;
}

// The pipeline's map as the writers read it.
MapReader MapOf(const Pipeline& p) {
  return [&p](const MapVisitor& visit, std::string* error) { return p.ForEachMapPoint(visit, error); };
}

std::pair<Status, WindowPrediction> RunTask(const WindowTask& task) {
  std::pair<Status, WindowPrediction> r;
  if (task) r.first = task(&r.second);
  return r;
}

}  // namespace

void ReadOutputFlags(cli::Args& args, RunnerOptions* ro) {
  ro->quiet = args.flag("quiet");
  ro->save_depth = args.flag("save-depth");
  ro->save_uncertainty = args.flag("save-uncertainty");
  ro->pipeline.build_map = !args.flag("no-map");
}

std::string ReadLoopRetrievalFlags(cli::Args& args, core::RetrievalConfig* retrieval) {
  if (!ParseDouble(args.get("loop-min-similarity", "0.85"), -1.0, 1.0, &retrieval->min_similarity))
    return "--loop-min-similarity must be a number in [-1, 1]";
  if (!ParseInt(args.get("loop-min-gap", "0"), 0, 1 << 20, &retrieval->min_gap))
    return "--loop-min-gap must be an integer >= 0";
  return "";
}

int RunOnline(const RunnerOptions& ro, FrameSource* source, OutputDir* out, bool json,
              const std::string& header) {
  OnlineRunner runner(ro, source, out);
  bool bad_input = false;
  if (Status st = runner.Run(&bad_input); !st.ok()) {
    out->RemoveWritten();  // the failure rule (outputs/outputs.h): no output that looks complete but is not
    return bad_input ? BadInput(ro.command, st) : Fail(ro.command, st);
  }
  if (json) {
    std::printf("%s\n", ReportJson(runner.report(), false).c_str());
  } else {
    if (!header.empty()) std::printf("%s\n", header.c_str());
    PrintReport(runner.report());
  }
  // A malformed stream ends like its end: the good frames' outputs stay (the report says "stopped: input
  // error"), and the exit code says the input was bad.
  if (Status end = source->end_status(); !end.ok()) return BadInput(ro.command, end);
  return 0;
}

OnlineRunner::OnlineRunner(const RunnerOptions& opt, FrameSource* source, OutputDir* out)
    : opt_(opt),
      source_(source),
      out_(out),
      pipe_([&] {
        PipelineOptions po = opt.pipeline;
        po.spill_dir = out->dir();  // the map waits for the final poses in an unnamed file there
        return po;
      }()),
      progress_(opt.command, source->frames(), opt.quiet),
      files_(out) {}

// A job still running on the worker must finish before the runner (and the source it reads) goes away.
OnlineRunner::~OnlineRunner() {
  for (Job& j : jobs_)
    if (j.result.valid()) j.result.wait();
}

// Cooperative SIGINT / SIGTERM for the lifetime of a run (apps/signals.h).
struct CooperativeScope {
  CooperativeScope() { cli::set_cooperative(true); }
  ~CooperativeScope() { cli::set_cooperative(false); }
};

Status OnlineRunner::Run(bool* bad_input) {
  *bad_input = false;
  const CooperativeScope cooperative;
  const auto t0 = Clock::now();
  std::vector<SourceFrame> batch;
  for (bool done = false; !done;) {
    if (!stopped_ && cli::stop_requested()) {  // the frames seen so far are finished and written
      stopped_ = true;
      source_->RequestStop();
      DropWaitingJobs();
    }
    batch.clear();
    if (Status st = source_->Next(&batch, &done); !st.ok()) {
      *bad_input = source_->input_fault();
      return st;
    }
    for (SourceFrame& sf : batch)
      if (Status st = Frame(sf); !st.ok()) {
        *bad_input = input_fault_;
        return st;
      }
    progress_.Update(source_->consumed());
  }
  stopped_ = stopped_ || cli::stop_requested();  // a signal that ended a waiting read
  // The end of the stream waits for the windows still queued or running.
  if (Status st = ApplyWindows(std::max(0, pipe_.frames() - 1), true); !st.ok()) {
    *bad_input = input_fault_;
    return st;
  }
  progress_.Finish();
  return Finish(std::chrono::duration<double>(Clock::now() - t0).count());
}

// A stop: the windows not started yet are dropped (loop requests answered as rejected); a running one
// finishes.
void OnlineRunner::DropWaitingJobs() {
  for (auto it = jobs_.begin(); it != jobs_.end();) {
    if (it->result.valid()) {
      ++it;
      continue;
    }
    if (it->request.is_loop())
      pipe_.RejectLoop(it->request.loop_i, it->request.loop_j, "not verified: stopped");
    it = jobs_.erase(it);
  }
}

// One frame: correct it, queue its windows, apply the finished ones, release inputs, write per-frame outputs.
Status OnlineRunner::Frame(SourceFrame& sf) {
  const int k = pipe_.frames();  // its stream position
  if (!opt_.pipeline.cfg.loop.enabled) sf.frame.descriptor.clear();
  stamps_.Add(sf.index);
  const auto c0 = Clock::now();
  const core::FrameReport& rep = pipe_.Push(sf.frame);
  thumbs_.Offer(k, sf.frame);
  Request(rep, k);
  SURE_RETURN_IF_ERROR(ApplyWindows(k, false));
  Release(rep, k);
  const double correction_ms = MsSince(c0);
  correction_ms_total_ += correction_ms;
  source_ms_total_ += sf.source_ms;
  files_.AddFrameLine(Json()
                          .integer("frame", sf.index)
                          .num("source_ms", sf.source_ms)
                          .num("correction_ms", correction_ms)
                          .done());
  return WriteFrame(sf, k);
}

// A due keyframe window and the loop-verification windows of this frame join the queue.
void OnlineRunner::Request(const core::FrameReport& rep, int k) {
  if (rep.keyframe.window_due && source_->window_mode() != WindowMode::none) {
    Job job;
    job.request.frames = rep.keyframe.window;
    job.due = k + source_->window_latency();
    jobs_.push_back(std::move(job));
  }
  for (const core::LoopCandidate& c : rep.loop_requests) {
    const long waiting =
        std::count_if(jobs_.begin(), jobs_.end(), [](const Job& j) { return j.request.is_loop(); });
    const char* reject = !source_->runs_loop_windows() ? "not verified: the source runs no windows"
                         : waiting >= kMaxLoopJobs     ? "not verified: loop-window queue full"
                         : &c != &rep.loop_requests.front()
                             ? "not verified: one loop window per keyframe (best "
                               "candidate)"
                             : nullptr;
    if (reject) {
      pipe_.RejectLoop(c.match, c.query, reject);
      continue;
    }
    Job job;
    job.request.frames = LoopWindowFrames(c.match, c.query);
    job.request.loop_i = c.match;
    job.request.loop_j = c.query;
    job.due = k + source_->window_latency();
    jobs_.push_back(std::move(job));
  }
}

void OnlineRunner::StartFront() {
  Job& job = jobs_.front();
  job.result = std::async(std::launch::async,
                          [task = source_->PrepareWindow(job.request)]() { return RunTask(task); });
}

// Applies the windows finished by stream position k (wait_all: every queued one), in request order, and
// those the source delivers itself; starts the next queued job on the worker.
Status OnlineRunner::ApplyWindows(int k, bool wait_all) {
  std::vector<WindowPrediction> delivered;
  if (Status st = source_->DeliveredWindows(k, &delivered); !st.ok()) {
    input_fault_ = source_->input_fault();
    return st;
  }
  for (const WindowPrediction& w : delivered) {
    pipe_.AddWindow(w, k);
    ++windows_run_;
  }
  const bool worker = source_->window_mode() == WindowMode::worker;
  while (!jobs_.empty()) {
    Job& job = jobs_.front();
    std::pair<Status, WindowPrediction> r;
    if (worker) {
      if (!job.result.valid()) StartFront();
      if (!wait_all && job.result.wait_for(std::chrono::seconds(0)) != std::future_status::ready) break;
      r = job.result.get();
    } else {
      if (!wait_all && job.due > k) break;
      r = RunTask(source_->PrepareWindow(job.request));
    }
    const WindowRequest request = std::move(job.request);
    jobs_.pop_front();
    SURE_RETURN_IF_ERROR(ApplyJob(request, r, k));
  }
  if (worker && !jobs_.empty() && !jobs_.front().result.valid()) StartFront();
  return Status::Ok();
}

Status OnlineRunner::ApplyJob(const WindowRequest& request, const std::pair<Status, WindowPrediction>& r,
                              int k) {
  if (request.is_loop()) {
    ApplyLoopWindow(request, r);
    return Status::Ok();
  }
  if (!r.first.ok()) return Status::Error("window inference: " + r.first.message());
  if (r.second.frames.size() >= 2) {
    pipe_.AddWindow(r.second, k);
    ++windows_run_;
  }
  return Status::Ok();
}

// A finished loop window becomes a loop measurement (§6, Corrector::AddWindowLoop), or a rejected loop with
// the reason.
void OnlineRunner::ApplyLoopWindow(const WindowRequest& req, const std::pair<Status, WindowPrediction>& r) {
  const int i = req.loop_i, j = req.loop_j;
  if (!r.first.ok()) return (void)pipe_.RejectLoop(i, j, "window inference: " + r.first.message());
  const WindowPrediction& w = r.second;
  const auto at = [&](int id) {
    const auto it = std::find(w.frames.begin(), w.frames.end(), id);
    return it == w.frames.end() ? -1 : static_cast<int>(it - w.frames.begin());
  };
  const int ki = at(i), kj = at(j);
  if (ki < 0 || kj < 0) return (void)pipe_.RejectLoop(i, j, "loop window lacks an end frame");
  const auto depth = [&](int k) {
    return core::DepthMap{w.depth[k].data(), w.w, static_cast<int>(w.depth[k].size()) / std::max(1, w.w),
                          w.w};
  };
  (void)pipe_.AddWindowLoop({i, j, w.world_T_cam[ki], w.world_T_cam[kj], depth(ki), depth(kj)});
}

// Inputs retained for windows: the keyframes' (fixed and midpoints). Once a fixed keyframe arrives, no
// earlier frame can become a midpoint: the source may drop the other inputs before it, and keyframes no
// window will reach (older than the last 2 × window_size keyframes), unless a queued scale window still needs
// them.
void OnlineRunner::Release(const core::FrameReport& rep, int k) {
  if (rep.keyframe.fixed) keyframes_.push_back(k);
  if (rep.keyframe.midpoint >= 0)
    keyframes_.insert(std::lower_bound(keyframes_.begin(), keyframes_.end(), rep.keyframe.midpoint),
                      rep.keyframe.midpoint);
  if (!rep.keyframe.fixed) return;
  const size_t keep = 2 * static_cast<size_t>(opt_.pipeline.cfg.keyframes.window_size);
  const int oldest_kf = keyframes_.size() > keep ? keyframes_[keyframes_.size() - keep] : 0;
  keyframes_.erase(keyframes_.begin(), std::lower_bound(keyframes_.begin(), keyframes_.end(), oldest_kf));
  source_->Release(k, [&](int id) {
    if (std::binary_search(keyframes_.begin(), keyframes_.end(), id)) return true;
    for (const Job& jb : jobs_)
      if (!jb.request.is_loop() &&
          std::find(jb.request.frames.begin(), jb.request.frames.end(), id) != jb.request.frames.end())
        return true;
    return false;
  });
}

Status OnlineRunner::WriteFrame(const SourceFrame& sf, int k) {
  const StreamFrame& f = sf.frame;
  if (opt_.save_depth) SURE_RETURN_IF_ERROR(WriteDepthPng(*out_, sf.index, f.w, f.h, f.depth));
  if (opt_.save_uncertainty && !f.log_var_u.empty())
    SURE_RETURN_IF_ERROR(WriteUncertaintyPng(*out_, sf.index, f.w, f.h, f.log_var_u, f.log_var_v));
  if (k % opt_.checkpoint_every != opt_.checkpoint_every - 1) return Status::Ok();
  SURE_RETURN_IF_ERROR(ChainStatus());
  SURE_RETURN_IF_ERROR(files_.Checkpoint(k + 1, pipe_.SettledFrames(), Poses(core::Stage::full),
                                         Poses(core::Stage::raw), stamps_));
  return ChainStatus();  // the poses the checkpoint read back
}

Status OnlineRunner::ChainStatus() const {
  const core::Status st = pipe_.chain_status();
  return st.ok() ? Status::Ok() : Status::Error(st.message());
}

// The final outputs, the per-stage ATE and report.json.
Status OnlineRunner::Finish(double seconds) {
  SURE_RETURN_IF_ERROR(
      files_.Finish(pipe_.frames(), Poses(core::Stage::full), Poses(core::Stage::raw), stamps_));
  SURE_RETURN_IF_ERROR(ChainStatus());
  if (opt_.pipeline.build_map) SURE_RETURN_IF_ERROR(WritePointCloud(*out_, pipe_.map_points(), MapOf(pipe_)));
  SURE_RETURN_IF_ERROR(ChainStatus());
  const core::Trajectory* own_gt = source_->ground_truth();
  if (own_gt) SURE_RETURN_IF_ERROR(WriteTum(*out_, "trajectory_gt.tum", stamps_.All(), own_gt->poses));
  RunReport& r = report_;
  const core::Trajectory* gt = opt_.gt ? opt_.gt : own_gt;
  const std::vector<double> gs = GtStamps();
  if (gt && !gt->poses.empty() && stamps_.size() > 0) {
    const double first = gs.size() > 1 ? gs[1] : gs[0];  // frame 0 excluded
    r.ate_raw = AteSim3(gs, pipe_.Trajectory(core::Stage::raw), *gt, first);
    r.ate_gn = AteSim3(gs, pipe_.Trajectory(core::Stage::gn), *gt, first);
    r.ate_scale = AteSim3(gs, pipe_.Trajectory(core::Stage::scale), *gt, first);
    r.ate_full = AteSim3(gs, pipe_.Trajectory(core::Stage::full), *gt, first);
    r.has_ate = true;
    // A diagnostic: without it the outputs stand, the ATE keys are null.
    for (const StageAte* a : {&r.ate_raw, &r.ate_gn, &r.ate_scale, &r.ate_full})
      if (r.has_ate && !a->ok) {
        r.has_ate = false;
        std::fprintf(stderr, "suremap %s: warning: no ATE against %s: %s\n", opt_.command,
                     opt_.gt ? opt_.gt_name.c_str() : "the scene's exact poses", a->error.c_str());
      }
  }
  r.command = opt_.command;
  r.input = source_->input();
  r.uncertainty_source = source_->uncertainty_source();
  r.loop_closure = opt_.loop_closure;
  r.out_dir = out_->dir();
  const Status end = source_->end_status();
  r.source_json = WithMember(source_->DescribeJson(), "stopped",
                             json_quote(stopped_    ? "signal"
                                        : !end.ok() ? "input error: " + end.message()
                                                    : "end of input"));
  r.pipeline_json = PipelineJson(pipe_);
  r.loop_list_json = LoopListJson(pipe_, stamps_);
  r.frames = pipe_.frames();
  r.width = source_->width();
  r.height = source_->height();
  r.windows_run = windows_run_;
  r.scale_anchors = pipe_.scale_anchors();
  r.gn_edges_run = pipe_.gn_edges_run();
  r.gn_edges_accepted = pipe_.gn_edges_accepted();
  r.loops = pipe_.loops_accepted();
  r.loop_candidates = static_cast<int>(pipe_.loops().size());
  r.seconds = seconds;
  r.source_ms_total = source_ms_total_;
  r.correction_ms_total = correction_ms_total_;
  r.peak_rss_bytes = PeakRssBytes();
  SURE_RETURN_IF_ERROR(ChainStatus());  // the ATE's poses
  SURE_RETURN_IF_ERROR(out_->Write("report.json", ReportJson(r, true) + "\n"));
  SURE_RETURN_IF_ERROR(WriteHtml(gt));
  return ChainStatus();
}

// The stamps the ground truth is associated with: RunnerOptions::gt_stamps of the streamed positions, else
// the frame indices.
std::vector<double> OnlineRunner::GtStamps() const {
  if (opt_.gt_stamps.size() < static_cast<size_t>(stamps_.size())) return stamps_.All();
  return std::vector<double>(opt_.gt_stamps.begin(), opt_.gt_stamps.begin() + stamps_.size());
}

// OUT/report.html from the finished report (apps/suremap/outputs/report_html.h).
Status OnlineRunner::WriteHtml(const core::Trajectory* gt) {
  const RunReport& r = report_;
  HtmlReportInput html;
  html.command = r.command;
  html.facts = {{"input", r.input}, {"uncertainty", r.uncertainty_source}, {"loop closure", r.loop_closure}};
  html.pose_stride = 1 + pipe_.frames() / kHtmlPoses;
  for (auto [s, poses] : {std::pair{core::Stage::raw, &html.raw}, std::pair{core::Stage::full, &html.full}})
    pipe_.ForEachPose(s, 0, [&, poses = poses](int i, const Eigen::Isometry3d& T) {
      if (i % html.pose_stride == 0) poses->push_back(T);
    });
  for (const WindowRecord& w : pipe_.windows())
    html.windows.push_back({w.name, w.first, w.last, w.arrived_at, w.report.accepted, w.report.reason});
  for (const core::LoopRecord& l : pipe_.loops()) html.loops.push_back({l.i, l.j, l.accepted, l.reason});
  html.frames = pipe_.frames();
  html.gn_edges_run = pipe_.gn_edges_run();
  html.gn_edges_accepted = pipe_.gn_edges_accepted();
  html.loops_accepted = pipe_.loops_accepted();
  html.map_points = pipe_.map_points();
  html.map = MapOf(pipe_);
  html.stamp = [this](int k) { return stamps_[k]; };
  html.thumbnails = &thumbs_;
  if (gt && !gt->poses.empty()) html.gt = MatchGroundTruth(GtStamps(), *gt);
  if (r.has_ate)
    html.ate = {{"raw", r.ate_raw.rmse},
                {"+ GN only", r.ate_gn.rmse},
                {"+ scale only", r.ate_scale.rmse},
                {"full", r.ate_full.rmse}};
  return WriteReportHtml(*out_, html);
}

PoseRange OnlineRunner::Poses(core::Stage s) const {
  return [this, s](int from, const PoseVisit& visit) { pipe_.ForEachPose(s, from, visit); };
}

}  // namespace sure::app
