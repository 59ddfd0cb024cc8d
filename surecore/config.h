// The one tuning surface of surecore. Every default equals the authors' constant (RCL-Robotics/SURE-map,
// online/_streaming_pose.py) as documented in ../shared/docs/sure-map-method.md (§n below) and
// ../shared/docs/sigma-head.md §3. Loop closure / PGO (§6) is not in the authors' code; its section holds the
// peers' values (VGGT-Long, HorizonStream).
#pragma once

namespace sure::core {

// §3 Dense-point filtering (Eq. 4).
struct FilterConfig {
  double drop_fraction =
      0.10;  // drop this fraction of the least confident valid pixels (7-Scenes 0.10, NRGBD 0.20)
  double max_sigma = 0.0;   // if > 0: additionally drop pixels with σ_geo above this threshold [px]
  int stride = 5;           // evaluation stride (pixels kept on a stride × stride grid)
  double min_depth = 1e-3;  // depth must be in (min_depth, max_depth) [m] to be valid
  double max_depth = 10.0;  // 7-Scenes benchmark: > 10 m invalid
};

// §4 Uncertainty-weighted translation refinement (Eqs. 5–8, 12).
struct GaussNewtonConfig {
  int iterations = 3;                      // Gauss–Newton iterations
  int pixel_stride = 1;                    // use every pixel_stride-th source pixel (authors: 1 = all)
  double min_depth = 0.1;                  // segment_min_depth [m]
  double max_depth = 80.0;                 // segment_max_depth [m]
  double min_normal_norm = 0.5;            // |n| > 0.5 after bilinear sampling
  double max_dist_over_median = 3.0;       // point distance < 3 × median distance
  double sigma0 = 0.01;                    // plane_sigma_floor σ0 [m]
  double weight_alpha = 2.0;               // w = (median(std)/std)^α
  double weight_min = 0.0;                 // clamp of w
  double weight_max = 100.0;               //
  double damping = 1e-2;                   // λ in (H + λ (mean diag H + 1e-6) I)
  double step_clamp_eps = 1e-4;            // |Δt| ≤ |t_raw| + eps [m]
  double max_wrmse_ratio = 1.0;            // gate: wrmse_last / wrmse_first ≤ this
  bool hessian_check = false;              // KITTI only in the official runner
  double hessian_rel_threshold = 0.1;      // ‖H_σ − H_unit‖_F / ‖H_unit‖_F ≤ this
  double mu_with_hessian_check = 0.2;      // fusion weight μ when the Hessian check is on
  double mu_without_hessian_check = 0.04;  // ... and when it is off
  double mu() const { return hessian_check ? mu_with_hessian_check : mu_without_hessian_check; }
};

// §5 Keyframes (fixed stride + flow-triggered midpoints) and the window trigger.
struct KeyframeConfig {
  int regular_interval = 5;     // a fixed keyframe every 5 frames
  double max_mean_flow = 75.0;  // [px] mean induced flow to the last keyframe that triggers a midpoint
  double min_overlap = 0.7;     // ... only when the in-image overlap is above this
  int flow_sample_stride = 4;   // motion_sample_stride; samples at stride/2 + k·stride
  int min_flow_samples = 16;    // at least this many valid samples
  double min_depth = 0.1;       // (0.1, 80) m
  double max_depth = 80.0;      //
  int window_size = 20;         // keyframes per window inference
  int window_every = 10;        // a window every 10 fixed keyframes once window_size exist
};

// §5 Scale recalibration (Eqs. 9–11).
struct ScaleConfig {
  double min_depth = 0.1;             // segment_min_depth [m]
  double max_depth = 80.0;            // segment_max_depth [m]
  int min_valid = 512;                // segment_min_valid pixels for the inverse-depth fit
  double init_ratio_clamp_lo = 0.1;   // s0 = median(clamp(ρ_s/ρ_w, 0.1, 10))
  double init_ratio_clamp_hi = 10.0;  //
  double huber_quantile = 0.70;       // δ = 70th percentile of |ρ_s − s ρ_w|
  int irls_iterations = 5;            // ≤ 5 IRLS iterations
  double irls_rel_tol = 1e-4;         // relative tolerance on s
  double scale_lo = 0.1;              // clamp s to [0.1, 10]
  double scale_hi = 10.0;             //
  int baselines[4] = {2, 4, 8, 19};   // multi-baseline pairs (i, i+k) in the window
  double ratio_lo = 0.25;             // keep 0.25 < |t_w| / |t_s| < 4
  double ratio_hi = 4.0;              //
  int min_observations = 8;           // accept φ if ≥ 8 ratio observations ...
  double max_spread = 1.7;            // ... and q75/q25 of the per-baseline medians < 1.7
  double damping = 0.8;               // applied scale φ^d, d = 0.8 (KITTI, Oxford) or 0.5 (VBR)
  int sample_stride = 1;              // pixel stride of the inverse-depth fit (authors: 1 = every pixel)
};

// §6 Loop closure and Sim(3) pose-graph optimisation (not in the authors' code: the peers' values, VGGT-Long
// and HorizonStream, where they publish one). Owned by the loop-closure helper (cB).
struct RetrievalConfig {
  double min_similarity = 0.85;  // cosine similarity threshold (VGGT-Long 0.85)
  int min_gap = 0;  // temporal exclusion |i − j| > min_gap frames; 0: one window stride of the keyframe
                    // schedule (keyframes.window_every × regular_interval): nearer keyframes share a scale
                    // anchor, so a loop between them corrects less drift than its own error
  int nms_radius = 25;  // suppress candidates within ±25 frames of a better one (both peers)
  int top_k = 5;        // at most k candidates per query (HorizonStream top-k 5)
  // Keyframes with features (a grey image) are retrieved by a bag of binary words (vocabulary.h) instead of
  // their descriptor:
  bool bag_of_words = true;
  int vocabulary_keyframes = 0;   // the vocabulary: the ORB descriptors of the first such keyframes (0: as
                                  // many as a keyframe window holds, keyframes.window_size) ...
  int vocabulary_words = 1000;    // ... clustered into this many words (k-majority) ...
  int vocabulary_iterations = 5;  // ... in this many iterations
  double min_bow_score = 0.3;  // candidate: score ≥ this × the query's score with its predecessor (DBoW2's α)
  double bow_retain = 0.75;  // ... and ≥ this × the best candidate's score of the query (ORB-SLAM's 0.75)
};

struct LoopVerifyConfig {
  double min_inlier_fraction = 0.025;  // reject a measured loop supported by fewer than this fraction of the
                                       // source depth's samples (the stored map: the same at every size)
  double min_inlier_ratio = 0.15;      // ... or by a smaller fraction of the valid source pixels
  double max_rmse = 0.05;              // ... or with a larger inlier point-to-plane RMSE [m] (metric depth)
  double max_rotation_jump = 0.5;      // ... or disagreeing with the current estimate by more than this [rad]
  double max_translation_jump = 0.5;   // ... or [depth units] by more than this or ...
      // the loop's scale disagreement with the estimate (ρ = s_loop / s_estimate,
      // max(ρ, 1/ρ) − 1) times the estimated path from i to j: the drift a
      // scale error of that size accumulates along the path
  double min_eigenvalue = 1e-3;      // ... or with degenerate ICP geometry (smallest normalised eigenvalue)
  double weight_scale = 0.01;        // information weight 0.01 · sqrt(inliers / 24) (HorizonStream)
  double weight_inlier_unit = 24.0;  //
  double sequential_weight = 1.0;    // information weight of the sequential (odometry) edges
};

// Sparse features for loop verification (features.h) and the relative pose they give (loop_closure.h).
struct FeatureConfig {
  int max_features = 1000;  // strongest FAST corners kept per keyframe over the pyramid (ORB-SLAM: 1000
                            // over 8 levels at 640 × 480), per level in proportion to its area, ...
  int grid = 4;             // ... spread over grid × grid cells (at most a level's share / grid² per cell)
  int levels = 8;           // image pyramid: levels 1/scale_factor^k of the working size ...
  double scale_factor = 1.2;      // ... (ORB-SLAM's 8 levels at 1.2)
  int min_working_width = 320;    // level 0 is the image, up-sampled to this width when narrower
  int fast_threshold = 12;        // FAST-9 intensity threshold [grey levels]
  int max_hamming = 64;           // match: Hamming distance of the 256-bit descriptors at most this ...
  double ratio = 0.8;             // ... and below ratio × the second best (Lowe), mutual nearest neighbours
  int ransac_iterations = 1000;   // 3-point Sim(3) RANSAC (Umeyama with scale) on the matches' points
  double inlier_relative = 0.04;  // a match is an inlier when |s R p + t − q| ≤ this × q.z
  int min_inliers = 20;  // fewer feature inliers: no reliable initial pose, the candidate is rejected (a
                         // count of independent matches, not of pixels: the same at every image size)
  double min_inlier_ratio = 0.3;  // ... or a smaller fraction of the matches with depth at both ends
  double max_scale_ratio = 4.0;   // ... or a relative scale s outside [1 / this, this]
  int icp_levels = 2;  // ICP from the features' pose starts finer (strides 1, 2 on the stored depth)
};

struct IcpConfig {
  int max_iterations = 30;         // Gauss–Newton iterations per level
  int levels = 3;                  // coarse-to-fine pixel strides 4·2^k, k = levels−1 … 0
  double max_distance = 0.3;       // initial max point-to-point association distance [m]; halves per level
  double min_distance = 0.05;      // floor of the association gate [m]
  double huber_delta = 0.02;       // Huber threshold on the point-to-plane residual [m]
  double max_normal_angle = 0.5;   // reject pairs whose normals differ by more than this [rad]
  double min_depth = 0.1;          // depth validity (min_depth, max_depth) [m]
  double max_depth = 10.0;         //
  double convergence_step = 1e-6;  // stop when |Δξ| < this
  int normal_radius = 2;           // organised normals from central differences ±radius pixels
  int finest_stride = 4;           // pixel stride of the finest level (level k: finest_stride · 2^k)
  bool estimate_scale = false;     // Sim(3) ICP: also the scale of the source (loop ends at two scales)
};

struct PgoConfig {
  int max_iterations = 30;               // LM iterations (peers: 30)
  double lambda_init = 1e-6;             // initial damping λ0 (peers: 1e−6), Marquardt scaling of diag(H)
  double lambda_down = 0.5;              // λ ← 0.5 λ on an accepted step
  double lambda_up = 2.0;                // λ ← 2 λ on a rejected step
  double lambda_max = 1e8;               // give up when λ grows past this
  double function_tolerance = 1e-12;     // stop when the relative cost decrease is below this
  double step_tolerance = 1e-12;         // ... or the largest step component is below this
  double reuse_factorization_below = 0;  // after an accepted step lowering the cost by less than this
                                         // (relative), try a step from the same factorisation first
                                         // (block_lm.h; 0 = always factorise)
};

// The Corrector's online loop closure (corrector.h): retrieval at every fixed keyframe that carries a
// descriptor, verification of each candidate (ICP on the stored keyframe depths, or a measurement the runner
// supplies), accepted loops as Sim(3) pose-graph edges.
struct LoopConfig {
  bool enabled = false;
  bool verify_by_icp = true;  // the corrector verifies candidates itself (ICP between the two keyframes'
                              // stored depths); false: candidates become requests the runner answers with
                              // Corrector::AddLoopMeasurement (e.g. from a backbone window)
  int depth_subsample = 4;    // stored keyframe depth for verification: every 4th pixel in both axes (1/16 of
                              // the memory) ...
  int min_stored_width = 160;  // ... but never below this width: step = clamp(w / 160, 1, depth_subsample)
  // Budget of the retrievable keyframes (stored depth + descriptor) [bytes]; past it the keyframe closest
  // in raw position to its predecessor among the stored ones is forgotten (spatial thinning). <= 0: none.
  long long memory_bytes = 256LL << 20;
  bool icp_identity_init = true;  // ICP also from the identity (a revisit is a nearby view) besides the
                                  // current corrected relative pose; when both converge they must agree ...
  double icp_agree_translation = 0.05;  // ... within this [depth units] ...
  double icp_agree_rotation = 0.05;     // ... and this [rad], else the candidate is ambiguous (rejected);
  double icp_agree_scale = 0.05;        // Sim(3) ICP from the features: |log(s_icp / s_features)| ≤ this
  RetrievalConfig retrieval;
  FeatureConfig features;  // with grey images: ICP starts from the features' relative pose (else as above)
  LoopVerifyConfig verify;
  IcpConfig icp = [] {  // on the stored (down-sampled) depths: strides 1, 2, 4 there = 4, 8, 16 at full size
    IcpConfig c;
    c.finest_stride = 1;
    return c;
  }();
  PgoConfig pgo;
};

// The incremental Corrector (corrector.h): which stages run and what it keeps for late windows.
struct CorrectorConfig {
  bool refine_translation = true;  // §4: GN on every consecutive pair, fused with μ
  bool recalibrate_scale = true;   // §5: keyframes, window requests, scale anchors
  int keyframe_depth_cache = 40;   // stream depths of the last 40 keyframes stay available for late windows
};

struct Config {
  FilterConfig filter;
  GaussNewtonConfig gn;
  KeyframeConfig keyframes;
  ScaleConfig scale;
  LoopConfig loop;
  CorrectorConfig corrector;
};

}  // namespace sure::core
