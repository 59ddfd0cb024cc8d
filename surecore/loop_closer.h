// The loop closure of the incremental Corrector (sure-map-method.md §6, cfg.loop.enabled), apart from its
// per-edge correction: retrieval at fixed keyframes, what each retrievable keyframe keeps for verification,
// the verification of a candidate (ICP here, or a measurement from the runner), the accepted loop edges and
// the Sim(3) pose-graph optimisation of the corrected chain with them.
//
// Every fixed keyframe with a descriptor is a retrieval query over the earlier ones (LoopRetriever) and keeps
// a down-sampled copy of its depth (every step-th pixel, step = clamp(w / loop.min_stored_width, 1,
// loop.depth_subsample), with the matching Pinhole; bounded memory: no full-resolution depth is kept for
// loops) and, when the frame brings a grey image, its features (features.h, back-projected with the frame's
// depth). Each candidate (i older, j) is verified either by point-to-plane ICP of j's stored depth onto i's,
// a Sim(3) one initialised from the features' relative pose and scale (RANSAC over the matches; ICP must end
// near it) when both ends have features, else from the current corrected relative pose T_i^{-1} T_j and, with loop.icp_identity_init,
// also from the identity (both converged results must agree, else the candidate is rejected as ambiguous; the
// better-supported one is the measurement), or, with !loop.verify_by_icp, left pending for the runner's
// measurement (a backbone window's is checked against the two ends' features: CheckAgainstFeatures). Decide judges against the current corrected estimate; accepted loops become Sim(3) pose-graph
// edges, and Optimised() is then the PGO of the corrected chain (sequential edges = the corrected relative
// edges, weight loop.verify.sequential_weight) with the loop edges. The PGO result is cached and re-run only
// after an accepted loop or ChainChanged(); frames streamed since are chained from the last optimised node.
//
// Not thread-safe by itself: the Corrector calls it under its state lock, except Retrieve (streaming thread
// only) and Measure (const, on copies).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "surecore/camera.h"
#include "surecore/config.h"
#include "surecore/features.h"
#include "surecore/lie.h"
#include "surecore/loop_closure.h"
#include "surecore/pose_graph.h"
#include "surecore/vocabulary.h"

namespace sure::core {

// One loop candidate and what became of it.
struct LoopRecord {
  int i = 0, j = 0;         // the loop joins frames i (older) and j
  double similarity = 0.0;  // retrieval similarity (0 for a measurement without a candidate)
  bool decided = false;     // verified (ICP here, or a measurement arrived)
  bool accepted = false;    //
  std::string reason;       // "pending", "accepted" or why it was rejected
  int inliers = 0;          // of the measurement
  double rmse = 0.0;        //
  Sim3 i_T_j;               // the measured relative pose T_i^{-1} T_j (when decided)
};

// A loop-verification window's view of loop (i, j): its poses of both ends and their depths at the window's
// full resolution (brought to the stored loop depths' sub-sampling before the measurement).
struct LoopWindow {
  int i = 0, j = 0;
  Eigen::Isometry3d window_T_i = Eigen::Isometry3d::Identity(), window_T_j = Eigen::Isometry3d::Identity();
  DepthMap depth_i, depth_j;
};

// A depth map the corrector keeps (shared, immutable) with its intrinsics.
struct StoredDepth {
  std::shared_ptr<const std::vector<float>> data;
  int w = 0, h = 0;
  Pinhole K;
  DepthMap view() const { return {data ? data->data() : nullptr, w, h, w}; }
};

// Every step-th pixel of d in both axes, starting at 0, into a w × h map (0 where it falls outside d; the
// matching intrinsics: Pinhole::Subsampled).
std::vector<float> SubsampleInto(const DepthMap& d, int step, int w, int h);

class LoopCloser {
 public:
  explicit LoopCloser(const LoopConfig& cfg);

  // What verification keeps of a retrievable keyframe: its down-sampled depth and, with a grey image, its
  // features.
  struct End {
    StoredDepth depth;
    std::shared_ptr<const KeyframeFeatures> features;
    long long bytes() const;  // the depth and the features' pixels, descriptors and points
  };
  struct Job {
    LoopCandidate c;
    End end_i, end_j;
    Sim3 estimate;  // the current corrected i_T_j
  };

  // Streaming thread: the candidates of keyframe `frame` among the earlier ones (its descriptor is added
  // after the query) and what it keeps (*end).
  std::vector<LoopCandidate> Retrieve(int frame, const Eigen::VectorXf& descriptor, const DepthMap& depth,
                                      const Pinhole& K, const GrayView& gray, End* end);
  // Keeps `end` of `frame` (when it has a depth) under the memory budget: the stored keyframe nearest (its
  // camera centre, centre(frame)) to its stored predecessor is forgotten until the budget holds.
  void Keep(int frame, const End& end, const std::function<Eigen::Vector3d(int)>& centre);
  // Records the candidates as pending requests (!loop.verify_by_icp).
  void AddPending(const std::vector<LoopCandidate>& candidates);
  // The ICP verification jobs of keyframe `end_j`'s candidates against the corrected poses.
  std::vector<Job> Jobs(const std::vector<LoopCandidate>& candidates, const End& end_j,
                        const std::vector<Sim3>& poses) const;
  LoopMeasurement Measure(const Job& job, std::string* reject) const;
  // The stored features of keyframe `frame` (null when it has none).
  std::shared_ptr<const KeyframeFeatures> Features(int frame) const;
  // Why the two ends' features contradict measurement m (e.g. a backbone window's): they support no single
  // motion, or their relative pose's rotation differs by more than icp_agree_rotation or its translation by
  // more than icp_agree_translation plus the translation's share of their scale (|log s| |t|). "" when they
  // agree or an end has no features.
  std::string CheckAgainstFeatures(const LoopMeasurement& m, const KeyframeFeatures* fi,
                                   const KeyframeFeatures* fj) const;
  // Decides measurement m (reject: already rejected, with this reason) over `frames` fed frames against the
  // corrected poses; an accepted loop becomes a pose-graph edge. A pending request of the pair is answered in
  // place.
  LoopRecord Decide(const LoopMeasurement& m, double similarity, const char* reject, int frames,
                    const std::function<std::vector<Sim3>()>& corrected);

  // The corrected chain of relative edges (entry 0: the first pose), with the accepted loops optimised.
  std::vector<Sim3> Optimised(const std::vector<Eigen::Isometry3d>& edges) const;
  void ChainChanged() { ++chain_version_; }  // the corrected chain changed: the PGO is re-run

  bool Depth(int frame, std::vector<float>* depth, int* w, int* h, Pinhole* K) const;
  int DepthStep(int width) const;
  const std::vector<LoopRecord>& records() const { return loops_; }
  int accepted() const { return static_cast<int>(loop_edges_.size()); }
  PgoSummary last_pgo() const;
  int kept() const { return static_cast<int>(ends_.size()); }
  int forgotten() const { return forgotten_; }

 private:
  void Thin(const std::function<Eigen::Vector3d(int)>& centre);

  LoopConfig cfg_;
  LoopRetriever retriever_;     // keyframes without features
  BowRetriever bow_;            // keyframes with features (retrieval.bag_of_words)
  std::map<int, End> ends_;     // the retrievable keyframes
  long long memory_bytes_ = 0;  // their storage
  int forgotten_ = 0;
  std::vector<LoopRecord> loops_;
  std::vector<PoseGraphEdge> loop_edges_;
  long chain_version_ = 0;  // bumped by accepted loops and ChainChanged
  struct PgoCache {
    long version = -1;
    std::vector<Sim3> nodes;  // optimised poses of frames [0, nodes.size())
    PgoSummary summary;
  };
  mutable PgoCache pgo_;
};

}  // namespace sure::core
