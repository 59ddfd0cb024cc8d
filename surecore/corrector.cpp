#include "surecore/corrector.h"

#include <algorithm>
#include <cmath>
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
// Every step-th pixel in both axes, starting at 0 (the matching intrinsics: Pinhole::Subsampled).
std::shared_ptr<const std::vector<float>> SubsampleDepth(const DepthMap& d, int step, int* w, int* h) {
  *w = (d.w + step - 1) / step;
  *h = (d.h + step - 1) / step;
  auto v = std::make_shared<std::vector<float>>(static_cast<size_t>(*w) * *h);
  for (int y = 0; y < *h; ++y)
    for (int x = 0; x < *w; ++x) (*v)[static_cast<size_t>(y) * *w + x] = d.at(x * step, y * step);
  return v;
}
}  // namespace

Corrector::Corrector(const Config& cfg)
    : cfg_(cfg), selector_(cfg.keyframes), retriever_(cfg.loop.retrieval) {}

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
    frame = static_cast<int>(edges_.size());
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
      const Eigen::Isometry3d ref_T_cur = edges_[last].raw_world_T_cam.inverse() * e.raw_world_T_cam;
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
// (midpoint candidates; at least the current one, the next GN's prev).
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
}

// §6 online: retrieval at fixed keyframes, verification by ICP (or a request for the runner).
void Corrector::LoopStage(int frame, const FrameInput& in, FrameReport* rep) {
  const LoopConfig& lc = cfg_.loop;
  if (in.descriptor.size() == 0 || !selector_.IsFixed(frame)) return;
  const std::vector<LoopCandidate> cands = retriever_.Query(frame, in.descriptor);
  retriever_.Add(frame, in.descriptor);
  const int step = LoopDepthStep(in.depth.w);
  LoopEnd cur;
  if (!in.depth.empty()) {
    cur.depth.data = SubsampleDepth(in.depth, step, &cur.depth.w, &cur.depth.h);
    cur.depth.K = in.K.Subsampled(step);
  }
  if (!in.gray.empty() && !in.depth.empty())
    cur.features = std::make_shared<const KeyframeFeatures>(BackProjectFeatures(
        ExtractFeatures(in.gray, lc.features), in.depth, in.K, lc.icp.min_depth, lc.icp.max_depth));
  std::vector<LoopJob> jobs;
  {
    std::lock_guard<std::mutex> lock(state_mutex_);
    if (cur.depth.data) {
      loop_ends_[frame] = cur;
      loop_memory_bytes_ += cur.bytes();
      ThinLoopMemoryLocked();
    }
    if (!lc.verify_by_icp) {
      for (const LoopCandidate& c : cands) {
        LoopRecord r;
        r.i = c.match;
        r.j = c.query;
        r.similarity = c.similarity;
        r.reason = "pending";
        loops_.push_back(r);
      }
      rep->loop_requests = cands;
      return;
    }
    if (cands.empty()) return;
    const std::vector<Sim3> poses = CorrectedLocked();
    for (const LoopCandidate& c : cands) {
      LoopJob jb{c, {}, cur, poses[c.match].inverse() * poses[c.query]};
      if (auto it = loop_ends_.find(c.match); it != loop_ends_.end()) jb.end_i = it->second;
      jobs.push_back(jb);
    }
  }
  for (const LoopJob& jb : jobs) {  // measured outside the lock
    std::string reject;
    const LoopMeasurement m = MeasureLoop(jb, &reject);
    std::lock_guard<std::mutex> lock(state_mutex_);
    rep->loops.push_back(DecideLocked(m, jb.c.similarity, reject.empty() ? nullptr : reject.c_str()));
  }
}

// The measurement of one candidate: ICP of j's stored depth (source) onto i's (target). With features at both
// ends ICP starts from their relative pose and must end near it; without, it starts from the estimate and,
// with icp_identity_init, also from the identity (both converged results must agree).
LoopMeasurement Corrector::MeasureLoop(const LoopJob& jb, std::string* reject) const {
  const LoopConfig& lc = cfg_.loop;
  const int i = jb.c.match, j = jb.c.query;
  LoopMeasurement m;
  m.i = i;
  m.j = j;
  if (!jb.end_i.depth.data || !jb.end_j.depth.data) {
    *reject = "no stored depth at one end";
    return m;
  }
  const StoredDepth &di = jb.end_i.depth, &dj = jb.end_j.depth;
  const auto icp = [&](const Eigen::Isometry3d& init, const IcpConfig& ic) {
    return PointToPlaneIcp(dj.view(), dj.K, di.view(), di.K, init, ic);
  };
  const auto agree = [](const IcpResult& a, const Eigen::Isometry3d& b, double t, double r) {
    const Eigen::Isometry3d d = a.target_T_source.inverse() * b;
    return d.translation().norm() <= t && so3_log(d.linear()).norm() <= r;
  };
  if (jb.end_i.features && jb.end_j.features) {
    const FeaturePose fp =
        RelativePoseFromFeatures(i, *jb.end_i.features, j, *jb.end_j.features, lc.features);
    if (!fp.ok) {
      *reject = fp.reason;
      return m;
    }
    const FeatureConfig& fc = lc.features;
    IcpConfig ic = lc.icp;
    ic.levels = std::min(ic.levels, fc.icp_levels);
    const IcpResult r = icp(fp.i_T_j, ic);
    if (r.converged && !agree(r, fp.i_T_j, lc.icp_agree_translation, lc.icp_agree_rotation))
      *reject = "ICP moved away from the features' relative pose";
    return MeasurementFromIcp(i, j, r);
  }
  IcpResult best = icp(jb.estimate.isometry(), lc.icp);
  if (lc.icp_identity_init) {
    const IcpResult r = icp(Eigen::Isometry3d::Identity(), lc.icp);
    if (r.converged && best.converged) {
      if (!agree(best, r.target_T_source, lc.icp_agree_translation, lc.icp_agree_rotation))
        *reject = "ICP from the estimate and from the identity disagree (ambiguous)";
      else if (r.inliers > best.inliers)
        best = r;
    } else if (r.converged) {
      best = r;
    }
  }
  return MeasurementFromIcp(i, j, best);
}

LoopRecord Corrector::AddLoopMeasurement(const LoopMeasurement& m) {
  std::lock_guard<std::mutex> lock(state_mutex_);
  return DecideLocked(m, 0.0);
}

LoopRecord Corrector::RejectLoop(int i, int j, const std::string& reason) {
  LoopMeasurement m;
  m.i = i;
  m.j = j;
  std::lock_guard<std::mutex> lock(state_mutex_);
  return DecideLocked(m, 0.0, reason.empty() ? "rejected by the runner" : reason.c_str());
}

LoopRecord Corrector::DecideLocked(const LoopMeasurement& m, double similarity, const char* reject) {
  LoopRecord r;
  r.i = m.i;
  r.j = m.j;
  r.similarity = similarity;
  r.decided = true;
  r.inliers = m.inliers;
  r.rmse = m.rmse;
  r.i_T_j = m.i_T_j;
  const int n = static_cast<int>(edges_.size());
  if (reject) {
    r.reason = reject;
  } else if (!cfg_.loop.enabled) {
    r.reason = "loop closure disabled";
  } else if (m.i < 0 || m.i >= m.j || m.j >= n) {
    r.reason = "loop must join frames 0 <= i < j < frames fed";
  } else {
    const std::vector<Sim3> poses = CorrectedLocked();
    const LoopDecision d = VerifyLoop(m, poses[m.i].inverse() * poses[m.j], cfg_.loop.verify);
    r.accepted = d.accepted;
    r.reason = d.reason;
    if (d.accepted) {
      loop_edges_.push_back(d.edge);
      ++chain_version_;
    }
  }
  // A pending request for the same pair is answered in place.
  for (LoopRecord& x : loops_)
    if (!x.decided && x.i == r.i && x.j == r.j) {
      if (similarity == 0.0) r.similarity = x.similarity;
      x = r;
      return r;
    }
  loops_.push_back(r);
  return r;
}

// Spatial thinning under the loop-memory budget: the stored keyframe nearest (raw camera centres) to its
// stored predecessor is forgotten (depth and descriptor), until the budget holds; the newest is kept.
void Corrector::ThinLoopMemoryLocked() {
  const long long budget = cfg_.loop.memory_bytes;
  while (budget > 0 && loop_ends_.size() > 2 && loop_memory_bytes_ + retriever_.bytes() > budget) {
    auto victim = loop_ends_.end();
    double best = std::numeric_limits<double>::infinity();
    auto prev = loop_ends_.begin();
    for (auto it = std::next(prev); std::next(it) != loop_ends_.end(); prev = it++) {
      const double d = (edges_[it->first].raw_world_T_cam.translation() -
                        edges_[prev->first].raw_world_T_cam.translation())
                           .norm();
      if (d < best || victim == loop_ends_.end()) best = d, victim = it;
    }
    loop_memory_bytes_ -= victim->second.bytes();
    retriever_.Remove(victim->first);
    loop_ends_.erase(victim);
    ++loop_forgotten_;
  }
}

int Corrector::loop_keyframes_kept() const {
  std::lock_guard<std::mutex> lock(state_mutex_);
  return static_cast<int>(loop_ends_.size());
}

int Corrector::loop_keyframes_forgotten() const {
  std::lock_guard<std::mutex> lock(state_mutex_);
  return loop_forgotten_;
}

int Corrector::LoopDepthStep(int width) const {
  const LoopConfig& lc = cfg_.loop;
  return std::clamp(width / std::max(1, lc.min_stored_width), 1, std::max(1, lc.depth_subsample));
}

bool Corrector::LoopDepth(int frame, std::vector<float>* depth, int* w, int* h, Pinhole* K) const {
  std::lock_guard<std::mutex> lock(state_mutex_);
  auto it = loop_ends_.find(frame);
  if (it == loop_ends_.end() || !it->second.depth.data) return false;
  const StoredDepth& d = it->second.depth;
  *depth = *d.data;
  *w = d.w;
  *h = d.h;
  *K = d.K;
  return true;
}

std::vector<LoopRecord> Corrector::loops() const {
  std::lock_guard<std::mutex> lock(state_mutex_);
  return loops_;
}

int Corrector::loops_accepted() const {
  std::lock_guard<std::mutex> lock(state_mutex_);
  return static_cast<int>(loop_edges_.size());
}

PgoSummary Corrector::last_pgo() const {
  std::lock_guard<std::mutex> lock(state_mutex_);
  if (pgo_.version < 0) {
    PgoSummary s;
    s.status = PgoStatus::kNoFreeNodes;
    s.message = "no pose-graph optimisation run (no accepted loop)";
    return s;
  }
  return pgo_.summary;
}

std::vector<Sim3> Corrector::CorrectedLocked() const {
  const std::vector<Eigen::Isometry3d> edges = EdgesLocked();
  const int n = static_cast<int>(edges.size());
  std::vector<Sim3> chain(n);
  for (int k = 0; k < n; ++k) chain[k] = k == 0 ? Sim3(edges[0]) : chain[k - 1] * Sim3(edges[k]);
  if (loop_edges_.empty() || n == 0) return chain;
  if (pgo_.version != chain_version_) {
    PoseGraph g;
    for (const Sim3& T : chain) g.AddNode(T);
    const Matrix7d info = IsotropicInformation(cfg_.loop.verify.sequential_weight);
    for (int k = 1; k < n; ++k) g.AddEdge({k - 1, k, Sim3(edges[k]), info});
    for (const PoseGraphEdge& e : loop_edges_) g.AddEdge(e);
    pgo_.summary = g.Optimize(cfg_.loop.pgo);
    pgo_.nodes = g.nodes();
    for (const Sim3& T : pgo_.nodes)
      if (!T.IsValid()) {
        pgo_.nodes = chain;
        break;
      }
    pgo_.version = chain_version_;
  }
  // Frames streamed since the last optimisation are chained from the last optimised node.
  std::vector<Sim3> out(n);
  const int m = std::min(n, static_cast<int>(pgo_.nodes.size()));
  for (int k = 0; k < n; ++k) out[k] = k < m ? pgo_.nodes[k] : out[k - 1] * Sim3(edges[k]);
  return out;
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
      if (id < 0 || id >= static_cast<int>(edges_.size())) {
        rep.reason = "window refers to a frame not fed yet";
        return rep;
      }
      stream_c[k] = edges_[id].raw_world_T_cam.translation();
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
  rep.anchor.frame = 0.5 * (in.frame_ids.front() + in.frame_ids.back());
  rep.anchor.log_scale = cfg_.scale.damping * std::log(rep.cue.phi);
  {
    std::lock_guard<std::mutex> lock(state_mutex_);
    auto pos = std::upper_bound(anchors_.begin(), anchors_.end(), rep.anchor.frame,
                                [](double f, const ScaleAnchor& a) { return f < a.frame; });
    anchors_.insert(pos, rep.anchor);
    ++chain_version_;  // the corrected chain changed: the loop PGO (if any) is re-run
  }
  rep.accepted = true;
  rep.reason = "accepted";
  return rep;
}

int Corrector::num_frames() const {
  std::lock_guard<std::mutex> lock(state_mutex_);
  return static_cast<int>(edges_.size());
}

std::vector<Eigen::Isometry3d> Corrector::RawPoses() const {
  std::lock_guard<std::mutex> lock(state_mutex_);
  std::vector<Eigen::Isometry3d> out;
  out.reserve(edges_.size());
  for (const Edge& e : edges_) out.push_back(e.raw_world_T_cam);
  return out;
}

std::vector<double> Corrector::EdgeFactors() const {
  std::lock_guard<std::mutex> lock(state_mutex_);
  std::vector<double> f;
  EdgeScaleFactors(anchors_, static_cast<int>(edges_.size()), &f);
  return f;
}

std::vector<ScaleAnchor> Corrector::anchors() const {
  std::lock_guard<std::mutex> lock(state_mutex_);
  return anchors_;
}

std::vector<Eigen::Isometry3d> Corrector::EdgesLocked() const {
  std::vector<double> factors;
  EdgeScaleFactors(anchors_, static_cast<int>(edges_.size()), &factors);
  const double mu = cfg_.gn.mu();
  std::vector<Eigen::Isometry3d> out(edges_.size(), Eigen::Isometry3d::Identity());
  for (size_t i = 0; i < edges_.size(); ++i) {
    const Edge& e = edges_[i];
    if (i == 0) {
      out[0] = e.raw_world_T_cam;
      continue;
    }
    const double s = std::isfinite(factors[i]) ? factors[i] : 1.0;
    Eigen::Vector3d t = FuseTranslation(e.t_raw, e.t_gn, e.gn_accepted, s, mu);  // Eq. (12)
    if (!t.allFinite()) t = e.t_raw;
    out[i].linear() = e.prev_R_cur;
    out[i].translation() = t;
  }
  return out;
}

std::vector<Eigen::Isometry3d> Corrector::CorrectedPoses() const {
  std::lock_guard<std::mutex> lock(state_mutex_);
  if (loop_edges_.empty()) {
    std::vector<Eigen::Isometry3d> edges = EdgesLocked();
    for (size_t i = 1; i < edges.size(); ++i) edges[i] = edges[i - 1] * edges[i];
    return edges;
  }
  const std::vector<Sim3> poses = CorrectedLocked();
  std::vector<Eigen::Isometry3d> out;
  out.reserve(poses.size());
  for (const Sim3& T : poses) out.push_back(T.isometry());
  return out;
}

}  // namespace sure::core
