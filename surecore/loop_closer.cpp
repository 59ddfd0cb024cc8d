#include "surecore/loop_closer.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "surecore/status.h"

namespace sure::core {

std::vector<float> SubsampleInto(const DepthMap& d, int step, int w, int h) {
  std::vector<float> out(static_cast<size_t>(w) * h, 0.0f);
  for (int y = 0; y < h && y * step < d.h; ++y)
    for (int x = 0; x < w && x * step < d.w; ++x)
      out[static_cast<size_t>(y) * w + x] = d.at(x * step, y * step);
  return out;
}

LoopCloser::LoopCloser(const LoopConfig& cfg) : cfg_(cfg), retriever_(cfg.retrieval), bow_(cfg.retrieval) {}

long long LoopCloser::End::bytes() const {
  const long long d = depth.data ? static_cast<long long>(depth.data->size()) * 4 : 0;
  const long long per_feature = sizeof(Eigen::Vector2f) + sizeof(BinaryDescriptor) + sizeof(Eigen::Vector3f);
  return d + (features ? static_cast<long long>(features->size()) * per_feature : 0);
}

std::vector<LoopCandidate> LoopCloser::Retrieve(int frame, const Eigen::VectorXf& descriptor,
                                                const DepthMap& depth, const Pinhole& K, const GrayView& gray,
                                                End* end) {
  const int step = DepthStep(depth.w);
  if (!depth.empty()) {
    end->depth.w = (depth.w + step - 1) / step;
    end->depth.h = (depth.h + step - 1) / step;
    end->depth.data =
        std::make_shared<const std::vector<float>>(SubsampleInto(depth, step, end->depth.w, end->depth.h));
    end->depth.K = K.Subsampled(step);
  }
  if (!gray.empty() && !depth.empty())
    end->features = std::make_shared<const KeyframeFeatures>(BackProjectFeatures(
        ExtractFeatures(gray, cfg_.features), depth, K, cfg_.icp.min_depth, cfg_.icp.max_depth));
  if (end->features && cfg_.retrieval.bag_of_words)
    return bow_.QueryAndAdd(frame, end->features->features.desc);
  std::vector<LoopCandidate> cands = retriever_.Query(frame, descriptor);
  retriever_.Add(frame, descriptor);
  return cands;
}

void LoopCloser::Keep(int frame, const End& end, const std::function<Eigen::Vector3d(int)>& centre) {
  if (!end.depth.data) return;
  ends_[frame] = end;
  memory_bytes_ += end.bytes();
  Thin(centre);
}

// Spatial thinning under the loop-memory budget: the stored keyframe nearest to its stored predecessor is
// forgotten (depth and descriptor), until the budget holds; the newest is kept.
void LoopCloser::Thin(const std::function<Eigen::Vector3d(int)>& centre) {
  const long long budget = cfg_.memory_bytes;
  while (budget > 0 && ends_.size() > 2 && memory_bytes_ + retriever_.bytes() + bow_.bytes() > budget) {
    auto victim = ends_.end();
    double best = std::numeric_limits<double>::infinity();
    auto prev = ends_.begin();
    for (auto it = std::next(prev); std::next(it) != ends_.end(); prev = it++) {
      const double d = (centre(it->first) - centre(prev->first)).norm();
      if (d < best || victim == ends_.end()) best = d, victim = it;
    }
    memory_bytes_ -= victim->second.bytes();
    retriever_.Remove(victim->first);
    bow_.Remove(victim->first);
    ends_.erase(victim);
    ++forgotten_;
  }
}

void LoopCloser::AddPending(const std::vector<LoopCandidate>& candidates) {
  for (const LoopCandidate& c : candidates) {
    LoopRecord r;
    r.i = c.match;
    r.j = c.query;
    r.similarity = c.similarity;
    r.reason = "pending";
    loops_.push_back(r);
  }
}

std::vector<LoopCloser::Job> LoopCloser::Jobs(const std::vector<LoopCandidate>& candidates, const End& end_j,
                                              const std::vector<Sim3>& poses) const {
  std::vector<Job> jobs;
  for (const LoopCandidate& c : candidates) {
    Job jb{c, {}, end_j, poses[c.match].inverse() * poses[c.query]};
    if (auto it = ends_.find(c.match); it != ends_.end()) jb.end_i = it->second;
    jobs.push_back(jb);
  }
  return jobs;
}

// The measurement of one candidate: ICP of j's stored depth (source) onto i's (target). With features at both
// ends ICP starts from their relative pose and must end near it; without, it starts from the estimate and,
// with icp_identity_init, also from the identity (both converged results must agree).
LoopMeasurement LoopCloser::Measure(const Job& jb, std::string* reject) const {
  const LoopConfig& lc = cfg_;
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
    // Sim(3) ICP from the features' relative pose and scale (the two ends' depths may differ in scale).
    IcpConfig ic = lc.icp;
    ic.levels = std::min(ic.levels, lc.features.icp_levels);
    ic.estimate_scale = true;
    const Eigen::Isometry3d init = Sim3(fp.i_T_j.R, fp.i_T_j.t).isometry();
    const IcpResult r = PointToPlaneIcp(dj.view(), dj.K, di.view(), di.K, init, ic, fp.i_T_j.s);
    const bool scale_agrees = std::abs(std::log(r.scale / fp.i_T_j.s)) <= lc.icp_agree_scale;
    if (r.converged && (!agree(r, init, lc.icp_agree_translation, lc.icp_agree_rotation) || !scale_agrees))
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

std::shared_ptr<const KeyframeFeatures> LoopCloser::Features(int frame) const {
  const auto it = ends_.find(frame);
  return it == ends_.end() ? nullptr : it->second.features;
}

std::string LoopCloser::CheckAgainstFeatures(const LoopMeasurement& m, const KeyframeFeatures* fi,
                                             const KeyframeFeatures* fj) const {
  if (!fi || !fj) return "";
  const FeaturePose fp = RelativePoseFromFeatures(m.i, *fi, m.j, *fj, cfg_.features);
  if (!fp.ok) return fp.reason;
  const double rot = so3_log(fp.i_T_j.R.transpose() * m.i_T_j.R).norm();
  const double dt = (fp.i_T_j.t - m.i_T_j.t).norm(),
               tol = cfg_.icp_agree_translation + std::abs(std::log(fp.i_T_j.s)) * fp.i_T_j.t.norm();
  if (rot <= cfg_.icp_agree_rotation && dt <= tol) return "";
  return strformat("the measurement disagrees with the features' relative pose (%.3f rad, %.3f > %.3f)", rot,
                   dt, tol);
}

LoopRecord LoopCloser::Decide(const LoopMeasurement& m, double similarity, const char* reject, int frames,
                              const std::function<std::vector<Sim3>()>& corrected) {
  LoopRecord r;
  r.i = m.i;
  r.j = m.j;
  r.similarity = similarity;
  r.decided = true;
  r.inliers = m.inliers;
  r.rmse = m.rmse;
  r.i_T_j = m.i_T_j;
  if (reject) {
    r.reason = reject;
  } else if (!cfg_.enabled) {
    r.reason = "loop closure disabled";
  } else if (m.i < 0 || m.i >= m.j || m.j >= frames) {
    r.reason = "loop must join frames 0 <= i < j < frames fed";
  } else {
    const std::vector<Sim3> poses = corrected();
    double path = 0.0;
    for (int k = m.i + 1; k <= m.j; ++k) path += (poses[k].t - poses[k - 1].t).norm();
    const LoopDecision d = VerifyLoop(m, poses[m.i].inverse() * poses[m.j], cfg_.verify, path);
    r.accepted = d.accepted;
    r.reason = d.reason;
    if (d.accepted) {
      loop_edges_.push_back(d.edge);
      ++chain_version_;
    }
  }
  for (LoopRecord& x : loops_)
    if (!x.decided && x.i == r.i && x.j == r.j) {
      if (similarity == 0.0) r.similarity = x.similarity;
      x = r;
      return r;
    }
  loops_.push_back(r);
  return r;
}

std::vector<Sim3> LoopCloser::Optimised(const std::vector<Eigen::Isometry3d>& edges) const {
  const int n = static_cast<int>(edges.size());
  std::vector<Sim3> chain(n);
  for (int k = 0; k < n; ++k) chain[k] = k == 0 ? Sim3(edges[0]) : chain[k - 1] * Sim3(edges[k]);
  if (loop_edges_.empty() || n == 0) return chain;
  if (pgo_.version != chain_version_) {
    PoseGraph g;
    for (const Sim3& T : chain) g.AddNode(T);
    const Matrix7d info = IsotropicInformation(cfg_.verify.sequential_weight);
    for (int k = 1; k < n; ++k) g.AddEdge({k - 1, k, Sim3(edges[k]), info});
    for (const PoseGraphEdge& e : loop_edges_) g.AddEdge(e);
    pgo_.summary = g.Optimize(cfg_.pgo);
    pgo_.nodes = g.nodes();
    for (const Sim3& T : pgo_.nodes)
      if (!T.IsValid()) {
        pgo_.nodes = chain;
        break;
      }
    pgo_.version = chain_version_;
  }
  std::vector<Sim3> out(n);
  const int m = std::min(n, static_cast<int>(pgo_.nodes.size()));
  for (int k = 0; k < n; ++k) out[k] = k < m ? pgo_.nodes[k] : out[k - 1] * Sim3(edges[k]);
  return out;
}

bool LoopCloser::Depth(int frame, std::vector<float>* depth, int* w, int* h, Pinhole* K) const {
  auto it = ends_.find(frame);
  if (it == ends_.end() || !it->second.depth.data) return false;
  const StoredDepth& d = it->second.depth;
  *depth = *d.data;
  *w = d.w;
  *h = d.h;
  *K = d.K;
  return true;
}

int LoopCloser::DepthStep(int width) const {
  return std::clamp(width / std::max(1, cfg_.min_stored_width), 1, std::max(1, cfg_.depth_subsample));
}

PgoSummary LoopCloser::last_pgo() const {
  if (pgo_.version < 0) {
    PgoSummary s;
    s.status = PgoStatus::kNoFreeNodes;
    s.message = "no pose-graph optimisation run (no accepted loop)";
    return s;
  }
  return pgo_.summary;
}

}  // namespace sure::core
