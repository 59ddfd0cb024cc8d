#include "surecore/corrector.h"

#include <algorithm>
#include <cmath>
#include <iterator>
#include <limits>

#include "surecore/lie.h"

namespace sure::core {

namespace {
std::shared_ptr<const std::vector<float>> CopyDepth(const DepthMap& d) {
  auto v = std::make_shared<std::vector<float>>(static_cast<size_t>(d.w) * d.h);
  for (int y = 0; y < d.h; ++y)
    std::copy(d.depth + static_cast<long>(y) * d.stride, d.depth + static_cast<long>(y) * d.stride + d.w,
              v->data() + static_cast<size_t>(y) * d.w);
  return v;
}
bool FinitePose(const Eigen::Isometry3d& T) {
  return T.matrix().allFinite();
}
// The frame a window's anchor refers to: its centre.
double AnchorFrame(const std::vector<int>& frame_ids) {
  return 0.5 * (frame_ids.front() + frame_ids.back());
}
// The first anchor at or after `frame`.
std::vector<ScaleAnchor>::const_iterator FirstAnchorFrom(const std::vector<ScaleAnchor>& anchors,
                                                         double frame) {
  return std::lower_bound(anchors.begin(), anchors.end(), frame,
                          [](const ScaleAnchor& a, double f) { return a.frame < f; });
}
constexpr int kSpillBatch = 64;  // settled frames go to the spill file this many at a time
// The loop options with the retrieval gap (0: one window stride of the keyframe schedule) and the
// vocabulary's keyframes (0: one keyframe window) resolved.
LoopConfig ResolvedLoopConfig(const Config& cfg) {
  LoopConfig loop = cfg.loop;
  if (loop.retrieval.min_gap <= 0)
    loop.retrieval.min_gap = cfg.keyframes.window_every * cfg.keyframes.regular_interval;
  if (loop.retrieval.vocabulary_keyframes <= 0)
    loop.retrieval.vocabulary_keyframes = cfg.keyframes.window_size;
  return loop;
}
}  // namespace

Corrector::Corrector(const Config& cfg)
    : cfg_(cfg), selector_(cfg.keyframes), loop_(ResolvedLoopConfig(cfg)) {
  boundary_.fill(Eigen::Isometry3d::Identity());
}

// One streamed frame: edge, refine (§4), keyframe (§5), store, loop (§6).
FrameReport Corrector::AddFrame(const FrameInput& in) {
  FrameReport rep;
  Edge e = MakeEdge(in, &rep);
  RefineEdge(in, &e, &rep);
  StoredDepth cur;
  if (!in.depth.empty()) cur = {CopyDepth(in.depth), in.depth.w, in.depth.h, in.K};
  if (cfg_.corrector.recalibrate_scale) rep.keyframe = SelectKeyframe(in, e, rep.frame);
  Store(e, cur, rep);
  if (cfg_.loop.enabled) LoopStage(rep.frame, in, &rep);
  return rep;
}

// The raw edge prev_T_cur = T_{i−1}^{-1} T_i (entry 0: the first pose itself); a non-finite input pose is
// replaced by the previous raw pose.
Corrector::Edge Corrector::MakeEdge(const FrameInput& in, FrameReport* rep) const {
  Edge e;
  Eigen::Isometry3d prev_raw = Eigen::Isometry3d::Identity();
  int frame;
  {
    std::lock_guard<std::mutex> lock(state_mutex_);
    frame = FramesLocked();
    if (frame > 0) prev_raw = edges_.back().raw_world_T_cam;
  }
  rep->frame = frame;
  e.raw_world_T_cam = in.world_T_cam;
  if (!FinitePose(in.world_T_cam)) {
    e.raw_world_T_cam = prev_raw;
    rep->pose_replaced = true;
  } else {
    // Edges use T^{-1} = [R^T | −R^T t]; a slightly non-orthonormal input rotation (e.g. poses printed with 7
    // digits) would make the re-chained edges drift, so the rotation is projected onto SO(3) first.
    e.raw_world_T_cam.linear() = so3_orthonormalize(in.world_T_cam.linear());
  }
  if (frame > 0) {
    const Eigen::Isometry3d prev_T_cur = prev_raw.inverse() * e.raw_world_T_cam;
    e.prev_R_cur = prev_T_cur.linear();
    e.t_raw = prev_T_cur.translation();
  } else {
    e.prev_R_cur = e.raw_world_T_cam.linear();
    e.t_raw = e.raw_world_T_cam.translation();
  }
  e.t_gn = e.t_raw;
  return e;
}

// §4: GN against the previous frame's depth, when there is an edge with depth at both ends.
void Corrector::RefineEdge(const FrameInput& in, Edge* e, FrameReport* rep) {
  const int frame = rep->frame;
  if (frame == 0) {
    rep->note = "first frame: no edge";
  } else if (!cfg_.corrector.refine_translation) {
    rep->note = "translation refinement disabled";
  } else if (rep->pose_replaced) {
    rep->note = "non-finite input pose: edge kept as identity";
  } else if (in.depth.empty()) {
    rep->note = "no depth for this frame";
  } else if (recent_.empty() || recent_.back().first != frame - 1 || !recent_.back().second.data) {
    rep->note = "no depth for the previous frame";
  } else {
    const StoredDepth& prev = recent_.back().second;
    Eigen::Isometry3d prev_T_cur = Eigen::Isometry3d::Identity();
    prev_T_cur.linear() = e->prev_R_cur;
    prev_T_cur.translation() = e->t_raw;
    rep->gn = SolveTranslationGN(in.depth, in.sigma, in.K, prev.view(), prev.K, prev_T_cur, cfg_.gn, &gn_ws_);
    rep->gn_run = true;
    if (rep->gn.accepted() && rep->gn.t_gn.allFinite()) {
      e->gn_accepted = true;
      e->t_gn = rep->gn.t_gn;
    }
  }
}

// §5: keyframe selection, with the motion check against the last keyframe (raw poses, that keyframe's K and
// size) when the selector asks for it.
KeyframeDecision Corrector::SelectKeyframe(const FrameInput& in, const Edge& e, int frame) {
  FlowStats flow;
  const FlowStats* flow_ptr = nullptr;
  if (!in.depth.empty() && selector_.NeedsMotionCheck(frame)) {
    const int last = selector_.last_keyframe();
    std::lock_guard<std::mutex> lock(state_mutex_);
    auto it = keyframe_depths_.find(last);
    if (it != keyframe_depths_.end() && last < frame) {
      const Eigen::Isometry3d ref_T_cur = EdgeAt(last).raw_world_T_cam.inverse() * e.raw_world_T_cam;
      const KeyframeConfig& k = cfg_.keyframes;
      flow = MeanInducedFlow(in.depth, in.K, it->second.K, it->second.w, it->second.h, ref_T_cur,
                             k.flow_sample_stride, k.min_depth, k.max_depth, k.min_flow_samples);
      flow_ptr = &flow;
    }
  }
  return selector_.Update(frame, flow_ptr);
}

// Stores the edge and the depths later steps need: keyframe depths (for windows, bounded by
// keyframe_depth_cache), the pinned depths of a requested window, and the frames since the last keyframe
// (midpoint candidates; at least the current one, the next GN's prev); then the frames settled so far may go
// to the spill file.
void Corrector::Store(const Edge& e, const StoredDepth& cur, const FrameReport& rep) {
  const int frame = rep.frame;
  std::lock_guard<std::mutex> lock(state_mutex_);
  edges_.push_back(e);
  if (cfg_.corrector.recalibrate_scale) {
    if (rep.keyframe.fixed && cur.data) keyframe_depths_[frame] = cur;
    if (rep.keyframe.midpoint >= 0) {
      for (const auto& [id, d] : recent_)
        if (id == rep.keyframe.midpoint && d.data) keyframe_depths_[id] = d;
    }
    if (rep.keyframe.window_due) {
      std::vector<StoredDepth>& pin = pinned_[rep.keyframe.window];
      for (int id : rep.keyframe.window) {
        auto it = keyframe_depths_.find(id);
        pin.push_back(it != keyframe_depths_.end() ? it->second : StoredDepth{});
      }
    }
    while (static_cast<int>(keyframe_depths_.size()) > std::max(1, cfg_.corrector.keyframe_depth_cache))
      keyframe_depths_.erase(keyframe_depths_.begin());
  }
  recent_.emplace_back(frame, cur);
  const int last_kf = selector_.last_keyframe();
  const int keep_from = cfg_.corrector.recalibrate_scale && last_kf >= 0 ? std::min(last_kf, frame) : frame;
  while (recent_.size() > 1 && recent_.front().first < keep_from) recent_.pop_front();
  SpillLocked();
}

// §6 online: retrieval at fixed keyframes, verification by ICP (or a request for the runner).
void Corrector::LoopStage(int frame, const FrameInput& in, FrameReport* rep) {
  if ((in.descriptor.size() == 0 && in.gray.empty()) || !selector_.IsFixed(frame)) return;
  LoopCloser::End cur;
  const std::vector<LoopCandidate> cands =
      loop_.Retrieve(frame, in.descriptor, in.depth, in.K, in.gray, &cur);
  std::vector<LoopCloser::Job> jobs;
  {
    std::lock_guard<std::mutex> lock(state_mutex_);
    loop_.Keep(frame, cur, [&](int id) { return Eigen::Vector3d(EdgeAt(id).raw_world_T_cam.translation()); });
    if (!cfg_.loop.verify_by_icp) {
      loop_.AddPending(cands);
      rep->loop_requests = cands;
      return;
    }
    if (cands.empty()) return;
    jobs = loop_.Jobs(cands, cur, CorrectedLocked());
  }
  for (const LoopCloser::Job& jb : jobs) {  // measured outside the lock
    std::string reject;
    const LoopMeasurement m = loop_.Measure(jb, &reject);
    std::lock_guard<std::mutex> lock(state_mutex_);
    rep->loops.push_back(DecideLocked(m, jb.c.similarity, reject.empty() ? nullptr : reject.c_str()));
  }
}

LoopRecord Corrector::AddLoopMeasurement(const LoopMeasurement& m) {
  std::lock_guard<std::mutex> lock(state_mutex_);
  return DecideLocked(m, 0.0);
}

LoopRecord Corrector::AddWindowLoop(const LoopWindow& lw) {
  const int i = lw.i, j = lw.j;
  std::vector<float> si, sj;
  int wi = 0, hi = 0, wj = 0, hj = 0;
  WindowLoopInput in;
  if (!LoopDepth(i, &si, &wi, &hi, &in.K_i) || !LoopDepth(j, &sj, &wj, &hj, &in.K_j) || wi != wj || hi != hj)
    return RejectLoop(i, j, "no stored stream depth at a loop end");
  const int step = LoopDepthStep(lw.depth_i.w);
  const std::vector<float> di = SubsampleInto(lw.depth_i, step, wi, hi),
                           dj = SubsampleInto(lw.depth_j, step, wj, hj);
  in.i = i;
  in.j = j;
  in.window_T_i = lw.window_T_i;
  in.window_T_j = lw.window_T_j;
  in.window_i = {di.data(), wi, hi, wi};
  in.window_j = {dj.data(), wj, hj, wj};
  in.stream_i = {si.data(), wi, hi, wi};
  in.stream_j = {sj.data(), wj, hj, wj};
  const WindowLoopResult m = MeasurementFromWindow(in, cfg_.scale);
  if (!m.ok) return RejectLoop(i, j, m.reason);
  std::shared_ptr<const KeyframeFeatures> fi, fj;
  {
    std::lock_guard<std::mutex> lock(state_mutex_);
    fi = loop_.Features(i);
    fj = loop_.Features(j);
  }
  if (const std::string why = loop_.CheckAgainstFeatures(m.measurement, fi.get(), fj.get()); !why.empty())
    return RejectLoop(i, j, why);
  return AddLoopMeasurement(m.measurement);
}

LoopRecord Corrector::RejectLoop(int i, int j, const std::string& reason) {
  LoopMeasurement m;
  m.i = i;
  m.j = j;
  std::lock_guard<std::mutex> lock(state_mutex_);
  return DecideLocked(m, 0.0, reason.empty() ? "rejected by the runner" : reason.c_str());
}

LoopRecord Corrector::DecideLocked(const LoopMeasurement& m, double similarity, const char* reject) {
  return loop_.Decide(m, similarity, reject, FramesLocked(), [&] { return CorrectedLocked(); });
}

int Corrector::loop_keyframes_kept() const {
  std::lock_guard<std::mutex> lock(state_mutex_);
  return loop_.kept();
}

int Corrector::loop_keyframes_forgotten() const {
  std::lock_guard<std::mutex> lock(state_mutex_);
  return loop_.forgotten();
}

int Corrector::LoopDepthStep(int width) const {
  return loop_.DepthStep(width);
}

bool Corrector::LoopDepth(int frame, std::vector<float>* depth, int* w, int* h, Pinhole* K) const {
  std::lock_guard<std::mutex> lock(state_mutex_);
  return loop_.Depth(frame, depth, w, h, K);
}

std::vector<LoopRecord> Corrector::loops() const {
  std::lock_guard<std::mutex> lock(state_mutex_);
  return loop_.records();
}

int Corrector::loops_accepted() const {
  std::lock_guard<std::mutex> lock(state_mutex_);
  return loop_.accepted();
}

PgoSummary Corrector::last_pgo() const {
  std::lock_guard<std::mutex> lock(state_mutex_);
  return loop_.last_pgo();
}

std::vector<Sim3> Corrector::CorrectedLocked() const {
  return loop_.Optimised(EdgesLocked());
}

WindowReport Corrector::AddWindow(const WindowInput& in) {
  WindowReport rep;
  const int n = static_cast<int>(in.frame_ids.size());
  if (n < 2 || static_cast<int>(in.world_T_cam.size()) != n || static_cast<int>(in.depth.size()) != n) {
    rep.reason = "window needs ≥ 2 frames with one pose and one depth map each";
    return rep;
  }
  for (int k = 0; k < n; ++k) {
    if (!FinitePose(in.world_T_cam[k])) {
      rep.reason = "non-finite window pose";
      return rep;
    }
    if (k > 0 && in.frame_ids[k] <= in.frame_ids[k - 1]) {
      rep.reason = "window frame ids must be strictly ascending";
      return rep;
    }
  }
  // Snapshot the stream side under the lock; fit outside it so streaming continues.
  std::vector<StoredDepth> stream(n);
  std::vector<Eigen::Vector3d> stream_c(n), window_c(n);
  {
    std::lock_guard<std::mutex> lock(state_mutex_);
    for (int k = 0; k < n; ++k) {
      const int id = in.frame_ids[k];
      Eigen::Isometry3d raw;
      if (id < 0 || id >= FramesLocked()) {
        rep.reason = "window refers to a frame not fed yet";
        return rep;
      }
      if (!RawPoseLocked(id, &raw)) {
        rep.reason = "a window frame's raw pose cannot be read back (spill_status)";
        return rep;
      }
      stream_c[k] = raw.translation();
      auto it = keyframe_depths_.find(id);
      if (it != keyframe_depths_.end()) stream[k] = it->second;
    }
    if (auto pin = pinned_.find(in.frame_ids); pin != pinned_.end()) {
      for (int k = 0; k < n; ++k)
        if (pin->second[k].data) stream[k] = pin->second[k];
      pinned_.erase(pin);
    }
  }
  std::vector<DepthMap> s_maps, w_maps;
  for (int k = 0; k < n; ++k) {
    DepthMap sv = stream[k].view();
    if (sv.empty() && k < static_cast<int>(in.stream_depth.size())) sv = in.stream_depth[k];
    if (sv.empty() || in.depth[k].empty() || sv.w != in.depth[k].w || sv.h != in.depth[k].h) continue;
    s_maps.push_back(sv);
    w_maps.push_back(in.depth[k]);
  }
  rep.pairs = static_cast<int>(s_maps.size());
  ScaleWorkspace ws;
  rep.eta = FitInverseDepthScale(s_maps.data(), w_maps.data(), rep.pairs, cfg_.scale, &ws);
  if (!rep.eta.ok) {
    rep.reason = rep.eta.reason;
    return rep;
  }
  for (int k = 0; k < n; ++k) window_c[k] = in.world_T_cam[k].translation() / rep.eta.scale;
  rep.cue = SegmentScaleCue(window_c.data(), stream_c.data(), n, cfg_.scale);
  if (!rep.cue.accepted) {
    rep.reason = rep.cue.reason;
    return rep;
  }
  rep.anchor.frame = AnchorFrame(in.frame_ids);
  rep.anchor.log_scale = cfg_.scale.damping * std::log(rep.cue.phi);
  {
    std::lock_guard<std::mutex> lock(state_mutex_);
    if (!KeepsSpilledLocked(rep.anchor.frame)) {
      rep.reason = "the window's anchor would move frames already spilled";
      return rep;
    }
    ++anchors_accepted_;
    auto pos = std::upper_bound(anchors_.begin(), anchors_.end(), rep.anchor.frame,
                                [](double f, const ScaleAnchor& a) { return f < a.frame; });
    anchors_.insert(pos, rep.anchor);
    loop_.ChainChanged();  // the loop PGO (if any) is re-run
  }
  rep.accepted = true;
  rep.reason = "accepted";
  return rep;
}

int Corrector::num_frames() const {
  std::lock_guard<std::mutex> lock(state_mutex_);
  return FramesLocked();
}

std::vector<Eigen::Isometry3d> Corrector::RawPoses() const {
  return StageTrajectory(Stage::raw);
}

std::vector<double> Corrector::EdgeFactors() const {
  std::lock_guard<std::mutex> lock(state_mutex_);
  std::vector<double> f;
  EdgeScaleFactors(anchors_, FramesLocked(), &f, spilled_);
  return f;
}

std::vector<ScaleAnchor> Corrector::anchors() const {
  std::lock_guard<std::mutex> lock(state_mutex_);
  return anchors_;
}

int Corrector::anchors_accepted() const {
  std::lock_guard<std::mutex> lock(state_mutex_);
  return anchors_accepted_;
}

Eigen::Isometry3d Corrector::StageEdgeLocked(Stage s, int i, double factor, double mu) const {
  const Edge& e = EdgeAt(i);
  Eigen::Isometry3d out = Eigen::Isometry3d::Identity();
  if (s == Stage::full) {
    const double f = std::isfinite(factor) ? factor : 1.0;
    Eigen::Vector3d t = FuseTranslation(e.t_raw, e.t_gn, e.gn_accepted, f, mu);  // Eq. (12)
    if (!t.allFinite()) t = e.t_raw;
    out.linear() = e.prev_R_cur;
    out.translation() = t;
    return out;
  }
  out = EdgeAt(i - 1).raw_world_T_cam.inverse() * e.raw_world_T_cam;
  if (s == Stage::gn && e.gn_accepted)
    out.translation() = FuseTranslation(out.translation(), e.t_gn, true, 1.0, mu);  // Eq. (12), s = 1
  if (s == Stage::scale && std::isfinite(factor)) out.translation() *= factor;
  return out;
}

// Every frame's full-stage edge (frame 0: its pose), for the loop PGO (loops keep the chain resident).
std::vector<Eigen::Isometry3d> Corrector::EdgesLocked() const {
  const int n = FramesLocked();
  std::vector<double> factors;
  EdgeScaleFactors(anchors_, n, &factors);
  const double mu = cfg_.gn.mu();
  std::vector<Eigen::Isometry3d> out(n, Eigen::Isometry3d::Identity());
  if (n > 0) out[0] = EdgeAt(0).raw_world_T_cam;
  for (int i = 1; i < n; ++i) out[i] = StageEdgeLocked(Stage::full, i, factors[i], mu);
  return out;
}

Eigen::Isometry3d Corrector::NextPoseLocked(Stage s, int i, const Eigen::Isometry3d& prev, double factor,
                                            double mu) const {
  if (s == Stage::raw || i == 0) return EdgeAt(i).raw_world_T_cam;
  return prev * StageEdgeLocked(s, i, factor, mu);
}

// The spilled frames from the file, then the tail chained on from the last spilled frame's pose.
void Corrector::ForEachPose(Stage s, int from, const PoseVisitor& visit) const {
  std::lock_guard<std::mutex> lock(state_mutex_);
  const int n = FramesLocked();
  from = std::max(0, from);
  if (s == Stage::full && loop_.accepted() > 0) {
    const std::vector<Sim3> poses = CorrectedLocked();
    for (int i = from; i < n; ++i) visit(i, poses[i].isometry());
    return;
  }
  if (from < spilled_) {
    if (Status st = spill_.Read(static_cast<int>(s), from, spilled_, visit); !st.ok()) {
      if (spill_status_.ok()) spill_status_ = st;
      return;
    }
  }
  std::vector<double> factors;
  EdgeScaleFactors(anchors_, n, &factors, spilled_);
  const double mu = cfg_.gn.mu();
  Eigen::Isometry3d T = boundary_[static_cast<int>(s)];
  for (int i = spilled_; i < n; ++i) {
    T = NextPoseLocked(s, i, T, factors[i - spilled_], mu);
    if (i >= from) visit(i, T);
  }
}

void Corrector::SpillSettled(const std::string& dir) {
  std::lock_guard<std::mutex> lock(state_mutex_);
  if (cfg_.loop.enabled || spill_.is_open()) return;
  spill_status_ = spill_.Open(dir);
}

Status Corrector::spill_status() const {
  std::lock_guard<std::mutex> lock(state_mutex_);
  return spill_status_;
}

int Corrector::SettledFrames() const {
  std::lock_guard<std::mutex> lock(state_mutex_);
  return SettledLocked();
}

// A frame's factor depends on the last anchor before it and those after it (EdgeScaleFactors), so an anchor
// at x changes only the frames after the latest anchor before x: the frames up to the latest anchor stay,
// unless a requested window's centre comes before that anchor.
int Corrector::SettledLocked() const {
  const int n = FramesLocked();
  if (loop_.accepted() > 0) return 0;
  if (!cfg_.corrector.recalibrate_scale) return n;
  const auto kept_by = [&](double x) {  // frames an anchor at x leaves as they are
    const auto it = FirstAnchorFrom(anchors_, x);
    return it == anchors_.begin() ? 0 : static_cast<int>(std::floor(std::prev(it)->frame)) + 1;
  };
  int settled = kept_by(std::numeric_limits<double>::infinity());
  for (const auto& [ids, depths] : pinned_) settled = std::min(settled, kept_by(AnchorFrame(ids)));
  return std::clamp(std::max(settled, spilled_), 0, n);
}

bool Corrector::KeepsSpilledLocked(double frame) const {
  if (spilled_ == 0) return true;
  const auto it = FirstAnchorFrom(anchors_, frame);
  return it != anchors_.begin() && std::prev(it)->frame >= spilled_ - 1;
}

bool Corrector::RawPoseLocked(int frame, Eigen::Isometry3d* T) const {
  if (frame >= offset_) return (*T = EdgeAt(frame).raw_world_T_cam), true;
  const Status st = spill_.Read(static_cast<int>(Stage::raw), frame, frame + 1,
                                [&](int, const Eigen::Isometry3d& pose) { *T = pose; });
  if (!st.ok() && spill_status_.ok()) spill_status_ = st;
  return st.ok();
}

// Frames [spilled_, target) to the file, once at least kSpillBatch have settled; the edges before the last
// of them and the anchors no later frame's factor depends on are dropped. The last keyframe stays resident
// (the motion check reads its raw pose).
void Corrector::SpillLocked() {
  if (!spill_.is_open() || !spill_status_.ok()) return;
  int target = SettledLocked();
  if (cfg_.corrector.recalibrate_scale) target = std::min(target, selector_.last_keyframe() + 1);
  if (target - spilled_ < kSpillBatch) return;
  std::vector<double> factors;
  EdgeScaleFactors(anchors_, target, &factors, spilled_);
  const double mu = cfg_.gn.mu();
  std::vector<ChainSpill::Record> records(target - spilled_);
  ChainSpill::Record T = boundary_;
  for (int i = spilled_; i < target; ++i) {
    for (int k = 0; k < ChainSpill::kStages; ++k)
      T[k] = NextPoseLocked(static_cast<Stage>(k), i, T[k], factors[i - spilled_], mu);
    records[i - spilled_] = T;
  }
  if (Status st = spill_.Append(records); !st.ok()) return (void)(spill_status_ = st);
  boundary_ = T;
  edges_.erase(edges_.begin(), edges_.begin() + (target - 1 - offset_));
  offset_ = target - 1;
  spilled_ = target;
  const auto first = FirstAnchorFrom(anchors_, spilled_);
  if (first != anchors_.begin()) anchors_.erase(anchors_.begin(), std::prev(first));
}

int Corrector::spilled_frames() const {
  std::lock_guard<std::mutex> lock(state_mutex_);
  return spilled_;
}

int Corrector::resident_frames() const {
  std::lock_guard<std::mutex> lock(state_mutex_);
  return FramesLocked() - spilled_;
}

size_t Corrector::chain_bytes() const {
  std::lock_guard<std::mutex> lock(state_mutex_);
  size_t bytes = edges_.capacity() * sizeof(Edge) + anchors_.capacity() * sizeof(ScaleAnchor);
  for (const auto& [ids, depths] : pinned_)
    bytes += ids.capacity() * sizeof(int) + depths.capacity() * sizeof(StoredDepth);
  return bytes;
}

std::vector<Eigen::Isometry3d> Corrector::StageTrajectory(Stage s) const {
  std::vector<Eigen::Isometry3d> out;
  ForEachPose(s, 0, [&](int, const Eigen::Isometry3d& T) { out.push_back(T); });
  return out;
}

std::vector<Eigen::Isometry3d> Corrector::CorrectedPoses() const {
  return StageTrajectory(Stage::full);
}

}  // namespace sure::core
