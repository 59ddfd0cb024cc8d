// The incremental SURE-Map self-correction (sure-map-method.md §4–5): a streaming runner feeds its per-frame
// predictions one by one and the keyframe-window predictions whenever they complete (possibly late, from
// another thread); the corrector returns the corrected camera-to-world poses at any time.
//
// clang-format off
//   AddFrame(i):    edge    raw prev_T_cur = T_{i−1}^{-1} T_i                                   (MakeEdge)
//                   refine  GN on (depth_i, σ_i) against depth_{i−1} (§4)                     (RefineEdge)
//                   keyframe selection and, when due, a window request (the frame ids
//                           to run the window model on) (§5)                                 (SelectKeyframe)
//                   store   the edge, keyframe depths, the depths a requested window pins    (Store)
//                   loop    retrieval and verification at fixed keyframes (§6)               (LoopStage)
//   AddWindow:      η from the window-vs-stream inverse depths, φ from the multi-baseline translation
//                   ratios, an anchor log φ^d at the window's centre frame (§5). Thread-safe.
//   CorrectedPoses: per-edge factors s_i interpolated between anchors, t_i = (1 − μ) s_i t_raw + μ t_gn
//                   (Eq. 12, accepted edges) or s_i t_raw, rotation kept, re-chained from the first raw pose.
// clang-format on
//
// Loop closure (§6, cfg.loop.enabled) is the LoopCloser's (loop_closer.h): retrieval and verification at
// fixed keyframes, candidates returned in FrameReport::loop_requests for the runner to answer with
// AddLoopMeasurement or AddWindowLoop when !loop.verify_by_icp; with accepted loops CorrectedPoses() is the
// PGO of the corrected chain.
//
// Settled frames (SettledFrames: nothing can change their stage poses any more) go, with SpillSettled, to an
// append-only file (chain_spill.h); the corrector then holds only the unsettled tail of its chain, the poses
// of the last settled frame and the anchors the tail's factors depend on, so its memory does not grow with
// the stream. Poses read back are bit for bit those of the corrector without a spill. With loop closure the
// chain stays resident (a loop's PGO moves every pose).
//
// The corrector copies what it needs (the previous depth, keyframe depths for late windows); input views are
// only read during the call. Degenerate input never produces a non-finite pose: a non-finite input pose is
// replaced by the previous raw pose and the report says so.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <deque>
#include <functional>
#include <map>
#include <mutex>
#include <string>
#include <utility>
#include <vector>

#include "surecore/camera.h"
#include "surecore/chain_spill.h"
#include "surecore/config.h"
#include "surecore/keyframes.h"
#include "surecore/lie.h"
#include "surecore/loop_closer.h"
#include "surecore/loop_closure.h"
#include "surecore/pose_graph.h"
#include "surecore/scale_recalibration.h"
#include "surecore/status.h"
#include "surecore/translation_gn.h"

namespace sure::core {

struct FrameInput {
  FrameInput() = default;
  FrameInput(const Eigen::Isometry3d& world_T_cam_, const Pinhole& K_, const DepthMap& depth_,
             const SigmaMap& sigma_ = {}, Eigen::VectorXf descriptor_ = {})
      : world_T_cam(world_T_cam_), K(K_), depth(depth_), sigma(sigma_), descriptor(std::move(descriptor_)) {}

  Eigen::Isometry3d world_T_cam = Eigen::Isometry3d::Identity();  // the stream's raw c2w prediction
  Pinhole K;
  DepthMap depth;              // stream depth (z, metres or the model's units); copied
  SigmaMap sigma;              // optional log-variances of the backward flow; read during the call only
  Eigen::VectorXf descriptor;  // optional global descriptor for loop retrieval (any length; empty = none)
  GrayView gray;               // optional grey image (loop verification features); read during the call only
};

struct FrameReport {
  int frame = -1;
  bool pose_replaced = false;  // the input pose was not finite: the previous raw pose was used instead
  bool gn_run = false;         // GN attempted on the edge (frame−1 → frame)
  GNSummary gn;                // its summary (t_gn == t_raw unless accepted)
  KeyframeDecision
      keyframe;           // keyframe.window_due: run the window model over keyframe.window, then AddWindow
  const char* note = "";  // why GN was not run, when it was not
  // Loop closure (cfg.loop.enabled): candidates retrieved at this frame that wait for AddLoopMeasurement
  // (!loop.verify_by_icp), and the loops decided during this call (ICP verification).
  std::vector<LoopCandidate> loop_requests;
  std::vector<LoopRecord> loops;
};

struct WindowInput {
  std::vector<int> frame_ids;                  // the requested keyframe ids, ascending
  std::vector<Eigen::Isometry3d> world_T_cam;  // window poses (any world frame and scale)
  std::vector<DepthMap> depth;  // window depths at the stream's resolution; read during the call
  // Optional, per frame: the stream's own depth of that frame, used where the corrector kept none (offline
  // input whose windows were chosen by another system, not by this corrector's keyframe selection).
  std::vector<DepthMap> stream_depth;
};

// The stage trajectories, re-chained from the first raw pose with the raw rotations:
//   raw    t_i = t_raw (the raw poses themselves)
//   gn     t_i = (1 − μ) t_raw + μ t_gn on accepted edges (Eq. 12 with s = 1)
//   scale  t_i = s_i t_raw (anchors only)
//   full   CorrectedPoses() (both, and the loop-closed PGO with accepted loops)
enum class Stage { raw, gn, scale, full };

struct WindowReport {
  bool accepted = false;
  int pairs = 0;  // window frames with a stored stream depth of the same size
  InverseDepthFit eta;
  ScaleCue cue;
  ScaleAnchor anchor;  // when accepted
  const char* reason = "";
};

class Corrector {
 public:
  explicit Corrector(const Config& cfg = Config{});

  // From now on settled frames go to an unnamed file in `dir` (else the system's temporary folder) as they
  // settle; call before the first frame. Does nothing with cfg.loop.enabled (the chain stays resident). A
  // failed write keeps the frames resident and a failed read ends ForEachPose early: both are in
  // spill_status(), the first error, naming the file.
  void SpillSettled(const std::string& dir);
  Status spill_status() const;
  // Frames [0, SettledFrames()) whose stage poses no window later in stream order (the keyframe schedule's
  // centres increase) can change: those up to the latest scale anchor, or up to the latest anchor before the
  // centre of a requested, unanswered window when that comes first; every frame without scale
  // recalibration; none once a loop is accepted (the PGO moves every pose). With a spill, at least the frames
  // spilled: a window whose anchor would move them is rejected.
  int SettledFrames() const;
  int spilled_frames() const;   // frames on disk (SpillSettled)
  int resident_frames() const;  // frames not on disk (num_frames() − spilled_frames())
  // Bytes held by the chain (edges, their capacity included), the anchors and the requested windows' records.
  size_t chain_bytes() const;

  FrameReport AddFrame(const FrameInput& in);
  WindowReport AddWindow(const WindowInput& in);  // callable from any thread
  // A measured loop i_T_j (i < j, both fed already), e.g. from backbone window inference around both ends;
  // verified against the current corrected estimate. Callable from any thread.
  LoopRecord AddLoopMeasurement(const LoopMeasurement& m);
  // A loop measured by a loop-verification window (MeasurementFromWindow over the stored loop depths of both
  // ends, η from the window-vs-stream depth ratio), decided as AddLoopMeasurement; rejected with the reason
  // when no measurement can be formed. Callable from any thread.
  LoopRecord AddWindowLoop(const LoopWindow& w);
  // The runner could not measure loop (i, j) (e.g. the window failed): answers the request as rejected.
  LoopRecord RejectLoop(int i, int j, const std::string& reason);
  // The stored (down-sampled) loop depth of keyframe `frame`: false when none is kept.
  bool LoopDepth(int frame, std::vector<float>* depth, int* w, int* h, Pinhole* K) const;
  // The sub-sampling step of the stored loop depths of a frame `width` pixels wide: every step-th pixel in
  // both axes, step = clamp(width / loop.min_stored_width, 1, loop.depth_subsample).
  int LoopDepthStep(int width) const;

  int num_frames() const;
  std::vector<Eigen::Isometry3d> RawPoses() const;
  std::vector<Eigen::Isometry3d> CorrectedPoses() const;
  std::vector<Eigen::Isometry3d> StageTrajectory(Stage s) const;
  // The stage-s poses of frames [from, num_frames()), in frame order, without holding the whole trajectory
  // (StageTrajectory is these poses collected). Visited under the corrector's lock: `visit` must not call
  // the corrector.
  using PoseVisitor = std::function<void(int frame, const Eigen::Isometry3d& world_T_cam)>;
  void ForEachPose(Stage s, int from, const PoseVisitor& visit) const;
  // The factors s_i of frames [num_frames() − resident_frames(), num_frames()) (every frame without a spill).
  std::vector<double> EdgeFactors() const;
  // The anchors the resident frames' factors depend on (every anchor without a spill), and how many windows
  // placed one.
  std::vector<ScaleAnchor> anchors() const;
  int anchors_accepted() const;
  std::vector<LoopRecord> loops() const;  // every candidate / measurement so far, in arrival order
  int loops_accepted() const;
  PgoSummary last_pgo() const;  // of the cached pose-graph optimisation (status kNoFreeNodes before any)
  const Config& config() const { return cfg_; }
  // Loop memory (cfg.loop.memory_bytes): retrievable keyframes kept, and forgotten by the budget.
  int loop_keyframes_kept() const;
  int loop_keyframes_forgotten() const;

 private:
  struct Edge {
    Eigen::Isometry3d raw_world_T_cam = Eigen::Isometry3d::Identity();
    Eigen::Matrix3d prev_R_cur = Eigen::Matrix3d::Identity();
    Eigen::Vector3d t_raw = Eigen::Vector3d::Zero();
    Eigen::Vector3d t_gn = Eigen::Vector3d::Zero();
    bool gn_accepted = false;
  };
  std::vector<Eigen::Isometry3d> EdgesLocked() const;
  int FramesLocked() const { return offset_ + static_cast<int>(edges_.size()); }
  const Edge& EdgeAt(int frame) const { return edges_[frame - offset_]; }
  // Edge i ≥ 1 of stage s (prev_T_cur) given its scale factor; the full stage's is Eq. (12).
  Eigen::Isometry3d StageEdgeLocked(Stage s, int i, double factor, double mu) const;
  // Frame i's stage-s pose after frame i − 1's (`prev`; frame 0: its raw pose).
  Eigen::Isometry3d NextPoseLocked(Stage s, int i, const Eigen::Isometry3d& prev, double factor,
                                   double mu) const;
  int SettledLocked() const;
  // Frame `frame`'s raw pose, from the resident edges or the spill file; false when it cannot be read.
  bool RawPoseLocked(int frame, Eigen::Isometry3d* T) const;
  // Whether an anchor at `frame` leaves the spilled frames' factors as they are.
  bool KeepsSpilledLocked(double frame) const;
  void SpillLocked();                         // the frames settled since the last spill, when enough have
  std::vector<Sim3> CorrectedLocked() const;  // PGO'd (when loops exist) corrected poses, Sim(3)
  LoopRecord DecideLocked(const LoopMeasurement& m, double similarity, const char* reject = nullptr);
  // The steps of AddFrame.
  Edge MakeEdge(const FrameInput& in, FrameReport* rep) const;
  void RefineEdge(const FrameInput& in, Edge* e, FrameReport* rep);
  KeyframeDecision SelectKeyframe(const FrameInput& in, const Edge& e, int frame);
  void Store(const Edge& e, const StoredDepth& cur, const FrameReport& rep);
  void LoopStage(int frame, const FrameInput& in, FrameReport* rep);

  Config cfg_;
  // Streaming-thread state (only AddFrame touches it).
  KeyframeSelector selector_;
  GNWorkspace gn_ws_;
  std::deque<std::pair<int, StoredDepth>> recent_;  // frames since the last keyframe (midpoint candidates)
  // Shared state, and loop_ but for its retrieval (streaming thread only).
  mutable std::mutex state_mutex_;  // guards the shared state below
  std::vector<Edge> edges_;
  std::map<int, StoredDepth> keyframe_depths_;
  std::map<std::vector<int>, std::vector<StoredDepth>>
      pinned_;                        // stream depths of requested, unanswered windows
  std::vector<ScaleAnchor> anchors_;  // sorted by frame
  int anchors_accepted_ = 0;
  LoopCloser loop_;
  // The spill (SpillSettled): frames [0, spilled_) are on disk; edges_ holds frames [offset_, n), offset_ =
  // spilled_ − 1 once there is a spill (the last settled frame's raw pose starts the tail's edges);
  // boundary_ holds that frame's pose in every stage.
  ChainSpill spill_;
  int spilled_ = 0, offset_ = 0;
  ChainSpill::Record boundary_;
  mutable Status spill_status_;
};

}  // namespace sure::core
