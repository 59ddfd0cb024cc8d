// The library API of the LingBot-Map runtime: open a Model once, then run any number of sessions on it.
//
//   std::unique_ptr<Model> model;            Model::open("m.surew", Precision::fp32, &model);
//   std::unique_ptr<StreamingSession> s;     StreamingSession::create(*model, H, W, {n, k, N, threads}, &s);
//   for each frame: s->push(image, &outputs);   // 0, 1 or n FrameOutputs, in frame order
//   s->finish(&outputs);                        // frames still held (a stream shorter than n)
//
// Streaming follows GCTStream.inference_streaming (spec §4): the first n frames are buffered and run jointly
// and bidirectionally (phase 1; their outputs come when the n-th arrives), then one frame per push; frame i ≥
// n is a keyframe iff (i − n) mod N == 0. Memory is planned at create() and bounded: the KV cache
// (kv_cache.h), the camera-head caches and the activation buffers; memory_bytes() reports it. The step
// buffers are sized for the n frames of phase 1 and cut to one frame once phase 1 ran (unless resident), so
// memory_bytes() drops then and never grows.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <optional>
#include <vector>

#include "runtime/image/image.h"
#include "runtime/network/aggregator.h"
#include "runtime/network/camera_head.h"
#include "runtime/network/dino.h"
#include "runtime/network/dpt_head.h"
#include "runtime/network/kv_cache.h"
#include "runtime/network/model.h"
#include "runtime/network/sigma_head.h"

namespace sure {

struct SessionOptions {
  int scale_frames = 8;       // n: scale frames (kept first in the cache), run jointly in phase 1
  int window = 64;            // k: the KV window, cached frames kept whole besides the scale frames
  int keyframe_interval = 1;  // N
  int threads = 1;
  Precision precision = Precision::fp32;  // must equal the model's; sets the KV cache's type (kv_type_for)
  // The KV cache's storage if not the precision's (the accuracy report's q8 weights alone / q8 KV alone).
  std::optional<kernels::KvType> kv_type;
  int max_frames = 1024;  // kept frames over the whole stream (the official 3D-RoPE table size)
  // Every page of the caches written at create(), and the phase-1 step buffers kept after phase 1: the
  // memory the session holds once max_frames frames are kept is resident from the start and never changes
  // (for a stream expected to fill its sessions: a live camera).
  bool resident = false;
  bool keep_intermediates = false;  // fill the FrameOutput fields marked "intermediates" (tests, debugging)
  bool single_step =
      false;  // the session runs phase 1 only (run_window): one layer's KV storage for all layers
};

// The KV cache's storage: fp32 → f32, bf16 → bf16, q8 → q8 (int8, a scale per token and head), unless
// o.kv_type says otherwise.
kernels::KvType kv_type_for(const SessionOptions& o);
// "f32" | "bf16" | "q8" (the --kv-dtype flag); kv_type_name is its inverse.
bool parse_kv_type(std::string_view text, kernels::KvType* out);
const char* kv_type_name(kernels::KvType t);

// Whether a phase-2 frame enters the caches: by the interval rule of SessionOptions (frame i ≥ n is kept iff
// (i − n) mod N == 0), or the caller's choice (an adaptive rule outside the session). Phase-1 frames are
// always kept.
enum class KeyframeChoice { by_interval, keep, skip };

// What a session holds, by part, in bytes reserved (the caches' pages are touched only as frames are
// written; *_in_use is what the cached frames hold).
struct SessionMemory {
  int64_t kv_cache = 0, kv_cache_in_use = 0;          // the aggregator's KV cache (kv_cache.h)
  int64_t camera_cache = 0, camera_cache_in_use = 0;  // the camera head's K/V of every kept frame
  int64_t block_scratch = 0;  // transformer-block activations, the largest step (DINO's and the aggregator's)
  int64_t dino = 0;           // DINO: resampled position embedding, patches, tokens (one frame)
  int64_t aggregator = 0;     // 2D- and 3D-RoPE tables (the largest step)
  int64_t camera_head = 0;    // camera-head activations
  int64_t dpt = 0, sigma = 0;  // the dense heads' workspaces (one frame)
  int64_t step = 0;            // the step's tokens, its 4 collected layers, pose outputs, the input frame
  int64_t total() const {
    return kv_cache + camera_cache + block_scratch + dino + aggregator + camera_head + dpt + sigma + step;
  }
};

struct FrameOutput {
  int index = 0;                         // position in the stream (or in the window)
  bool keyframe = true;                  // kept in the caches
  std::array<float, 9> pose_enc{};       // [t, q xyzw, fov_h, fov_w]
  std::vector<float> pose_enc_iters;     // [iterations, 9]
  std::array<float, 12> c2w{};           // [3, 4] camera-to-world (pose.h)
  std::array<double, 12> world_c2w{};    // c2w in double; in a WindowedStream, in the stream's world
  std::array<float, 9> K{};              // [3, 3] intrinsics in model-input pixels
  std::vector<float> depth, depth_conf;  // [H, W]
  std::vector<float> sigma_logvar;       // [2, H, W] log σ_u², log σ_v² (empty without a sigma head)
  std::vector<float> descriptor;         // [dino_dim] L2-normalised early-layer DINO descriptor
  // Intermediates (keep_intermediates only).
  std::vector<float> dino_patch_tokens;       // [Np, dim]
  std::vector<float> tokens_in;               // [P, dim] aggregator input
  std::array<std::vector<float>, 4> agg_out;  // [P, 2*dim] collected layers
};

class StreamingSession {
 public:
  static Status create(const Model& model, int height, int width, const SessionOptions& options,
                       std::unique_ptr<StreamingSession>* out);

  // One frame: 8-bit RGB of exactly height × width, or the normalised model input [3, H, W] (to_model_input).
  Status push(const ImageU8& frame, std::vector<FrameOutput>* out,
              KeyframeChoice kf = KeyframeChoice::by_interval);
  Status push_normalized(const float* chw, std::vector<FrameOutput>* out,
                         KeyframeChoice kf = KeyframeChoice::by_interval);
  // Whether the next push with `kf` keeps its frame, and whether the caches still have room for it
  // (kept_frames() < max_frames; a kept frame beyond that is an error: the caller restarts the stream).
  bool next_is_kept(KeyframeChoice kf) const;
  bool has_room() const { return cache_.cached_frames() < opt_.max_frames; }
  // The last failure was a non-finite output: the model file's fault (bad input), not the program's.
  bool model_fault() const { return model_fault_; }
  int kept_frames() const { return cache_.cached_frames(); }
  // End of stream: runs a phase 1 that got fewer than n frames and returns every frame still held.
  Status finish(std::vector<FrameOutput>* out);

  int height() const { return h_; }
  int width() const { return w_; }
  int frames_pushed() const { return pushed_; }
  int64_t memory_bytes() const { return memory().total(); }  // everything the session reserved
  SessionMemory memory() const;
  int64_t kv_cache_bytes() const { return cache_.bytes(); }
  int64_t kv_cache_bytes_in_use() const { return cache_.bytes_in_use() + cam_.bytes_in_use(); }
  const std::vector<float>& dino_pos_embed() const { return dino_.pos_embed(); }  // [1 + Np, dim]

 private:
  StreamingSession(const Model& model, int height, int width, const SessionOptions& options);
  Status run_step(int frames, bool keep, std::vector<FrameOutput>* out);
  void size_step_buffers(int frames);  // the step buffers for steps of at most `frames`
  void shrink_to_streaming();          // after phase 1: every step buffer cut to one frame
  Status check_finite(const FrameOutput& f);
  void emit(FrameOutput&& f, std::vector<FrameOutput>* out);

  const Model& m_;
  SessionOptions opt_;
  int h_, w_, ph_, pw_, P_, step_max_;
  int pushed_ = 0;    // frames pushed
  int buffered_ = 0;  // phase-1 frames embedded but not yet run
  bool finished_ = false;
  BlockScratch scratch_;  // DINO's and the aggregator's block activations (they never run at once)
  Dino dino_;
  Aggregator agg_;
  CameraHead cam_;
  KvCache cache_;
  DptWorkspace dpt_ws_;
  SigmaWorkspace sigma_ws_;
  std::vector<float> input_;                     // [3, H, W] normalised frame
  std::vector<float> tokens_;                    // [step_max·P, dim]
  std::array<std::vector<float>, 4> collected_;  // [step_max·P, 2·dim]
  std::vector<float> prev_last_;     // [P, 2·dim] previous frame's last collected layer (sigma head)
  std::vector<float> pose_, iters_;  // [step_max, 9], [step_max, I, 9]
  std::vector<std::vector<float>> pending_desc_, pending_dino_;  // phase-1 frames: descriptor, DINO tokens
  std::vector<FrameOutput> held_;                                // frame 0 waiting for frame 1's σ median
  bool model_fault_ = false;
};

}  // namespace sure
