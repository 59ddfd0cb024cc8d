// Loop closure (§6): retrieval of revisit candidates over per-frame global descriptors, and verification of a
// measured relative Sim(3) between the two ends into a weighted pose-graph edge.
//   retrieval:    cosine similarity of L2-normalised descriptors; candidates j of query i need |i − j| >
//   min_gap
//                 and similarity ≥ min_similarity; per query the best top_k after NMS (a candidate is dropped
//                 when a better kept one lies within nms_radius frames); offline, NMS also runs across
//                 queries (a pair (i, j) is dropped when a better kept pair has |Δi| ≤ r and |Δj| ≤ r).
//   verification: the measurement (backbone window or ICP between the two frames' depth maps) must be
//                 supported by enough inliers (a fraction of the source samples), a sufficient inlier ratio,
//                 a small RMSE and well-conditioned geometry, and must not rotate away from the current
//                 estimate by more than max_rotation_jump nor move by more than the drift the path between
//                 the ends allows at the scale error the loop measures; weight 0.01 · sqrt(inliers / 24) (HorizonStream), information w · I.
// Descriptors may come from the backbone (pooled early DINO tokens); ThumbnailDescriptor is a model-free
// stand-in.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <vector>

#include "surecore/config.h"
#include "surecore/features.h"
#include "surecore/icp.h"
#include "surecore/lie.h"
#include "surecore/pose_graph.h"

namespace sure::core {

struct LoopCandidate {
  int query = 0, match = 0;  // match < query
  double similarity = 0.0;
};

// Per-query selection: by similarity (best first), NMS over the match index (nms_radius), at most top_k.
std::vector<LoopCandidate> SelectCandidates(std::vector<LoopCandidate> candidates,
                                            const RetrievalConfig& config);

// Online retrieval: keeps the normalised descriptors of all frames added so far.
class LoopRetriever {
 public:
  explicit LoopRetriever(const RetrievalConfig& config) : cfg_(config) {}
  // Candidates for `frame` among the frames added before it (best first). Does not add it.
  std::vector<LoopCandidate> Query(int frame, const Eigen::VectorXf& descriptor) const;
  // Adds the descriptor of `frame` (frames in increasing order; an empty or non-finite descriptor is
  // skipped).
  void Add(int frame, const Eigen::VectorXf& descriptor);
  void Remove(int frame);  // forgets the descriptor of `frame` (if any)
  size_t size() const { return frames_.size(); }
  long long bytes() const;  // descriptor storage

 private:
  RetrievalConfig cfg_;
  std::vector<int> frames_;
  std::vector<Eigen::VectorXf> descriptors_;
};

// Offline retrieval over all frames (descriptor k belongs to frame k), with NMS across queries. Best first.
std::vector<LoopCandidate> RetrieveLoops(const std::vector<Eigen::VectorXf>& descriptors,
                                         const RetrievalConfig& config);

double CosineSimilarity(const Eigen::VectorXf& a, const Eigen::VectorXf& b);  // 0 for empty / zero vectors

// Model-free global descriptor: grey thumbnail (size × size box-filtered cells, rgb interleaved), zero mean,
// unit norm. Robust to small viewpoint changes, not to large ones; for tests and model-free runs.
Eigen::VectorXf ThumbnailDescriptor(const uint8_t* rgb, int w, int h, int size = 16);
// Model-free global descriptor: joint RGB histogram (bins³ per cell) on a grid × grid split of the image,
// square root (Hellinger), zero mean, unit norm. Tolerates the rotations and shifts of a revisit better than
// a thumbnail.
Eigen::VectorXf ColorHistogramDescriptor(const uint8_t* rgb, int w, int h, int bins = 4, int grid = 2);

struct LoopMeasurement {
  int i = 0, j = 0;  // the loop joins frames i (older) and j
  Sim3 i_T_j;        // measured T_i^{-1} T_j
  int samples = 0;   // source samples the support was counted over (valid or not)
  int inliers = 0;
  double inlier_ratio = 0.0;
  double rmse = 0.0;
  double min_eigenvalue = 1.0;  // conditioning of the measurement (1 when unknown)
};

LoopMeasurement MeasurementFromIcp(int i, int j, const IcpResult& icp);  // ICP with target = i, source = j

// A loop measured by backbone window inference over a few frames around both ends: the window's relative
// pose of the two ends (window scale) is brought to the stream's scale by η, the window-vs-stream inverse
// depth fit over both ends (FitInverseDepthScale, as the scale recalibration of §5: window ≈ η · stream).
// Support: the pixels of j whose window depth / η, moved into i by the measured pose, land on i's stream
// depth within rel_tol (relative; bilinear lookup away from depth edges); inliers = those pixels,
// inlier_ratio = inliers / pixels of j that project onto a valid depth of i, rmse = their RMS depth
// difference, min_eigenvalue = 1 (not measured).
struct WindowLoopInput {
  int i = 0, j = 0;
  Eigen::Isometry3d window_T_i = Eigen::Isometry3d::Identity(), window_T_j = Eigen::Isometry3d::Identity();
  DepthMap window_i, window_j;  // window depths at the resolution of the stream depths below
  DepthMap stream_i, stream_j;  // the stream's depths of i and j (e.g. Corrector::LoopDepth)
  Pinhole K_i, K_j;             // intrinsics of those maps
};
struct WindowLoopResult {
  bool ok = false;
  std::string reason;  // why no measurement could be formed
  double eta = 1.0;    // window / stream depth ratio
  LoopMeasurement measurement;
};
WindowLoopResult MeasurementFromWindow(const WindowLoopInput& in, const ScaleConfig& scale,
                                       double rel_tol = 0.05);

// A keyframe's features with the back-projected points of their pixels (camera frame, stream depth units);
// features without a valid depth at their pixel are dropped. The feature image and the depth map share the
// field of view: a feature pixel maps to the depth pixel by the ratio of the widths (nearest pixel).
struct KeyframeFeatures {
  Features features;
  std::vector<Eigen::Vector3f> points;
  size_t size() const { return points.size(); }
};
KeyframeFeatures BackProjectFeatures(const Features& f, const DepthMap& depth, const Pinhole& K_depth,
                                     double min_depth, double max_depth);

// The relative Sim(3) i_T_j of two keyframes from their image content: matched features (MatchFeatures), then
// a 3-point RANSAC over the matches' points, each sample fitted with Umeyama's scale (the two ends' depths
// may be at different scales when the stream drifts; deterministic: seeded by the pair), refitted on all
// inliers. Fails with a reason when too few matches or inliers support one motion, or the scale is
// implausible (max_scale_ratio).
struct FeaturePose {
  bool ok = false;
  std::string reason;
  Sim3 i_T_j;
  int matches = 0, inliers = 0;
};
FeaturePose RelativePoseFromFeatures(int i, const KeyframeFeatures& fi, int j, const KeyframeFeatures& fj,
                                     const FeatureConfig& config);

struct LoopDecision {
  bool accepted = false;
  std::string reason;  // why it was rejected, or "accepted"
  PoseGraphEdge edge;  // valid when accepted
};

// path_length: of the estimated trajectory from i to j (the translation may disagree by
// max(max_translation_jump, (max(ρ, 1/ρ) − 1) · path_length), ρ = the measured relative scale over the
// estimate's: the drift that a scale error as large as the one the loop measures accumulates on the path).
LoopDecision VerifyLoop(const LoopMeasurement& m, const Sim3& i_T_j_estimate, const LoopVerifyConfig& config,
                        double path_length = 0.0);

}  // namespace sure::core
