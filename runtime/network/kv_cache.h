// The geometric-context KV cache of the aggregator's global blocks (spec §2; FlashInfer semantics, §2.5):
//   scale frames  the first n cached frames, all P tokens, never evicted
//   window        the last k cached frames, all P tokens, the current keyframe included
//   trajectory    the `special` (= 6) tokens of every frame evicted from the window, kept to the end
// A kept frame (phase-1 frame or keyframe) trims the window to k first (the evicted frame's specials move
// to the trajectory, its slot takes the new frame), then is stored, then the step attends (the evicted
// frame's patch tokens are not attended). A frame not kept (non-keyframe) is stored in the transient slot,
// attends to the cache plus itself, and is forgotten: its K/V at a layer are dead once that layer attended,
// so one transient slot serves every layer. K/V are stored post-norm and post-RoPE, fp32, bf16 or q8 (int8
// with one fp32 scale per token and head, kernels/attention/attention.h).
//
// Everything is allocated once by init() from (n, k, max_frames): per layer n + k frame slots of P tokens
// and (max_frames − n − k + 1) × 6 trajectory tokens, plus the one transient slot, for K and V. Pages are
// only touched when written (unless make_resident()): the frame slots of all layers are one buffer on 2 MiB pages, the trajectory
// (6 tokens a frame and layer, growing slowly) is on 4 KiB pages so that its first frame does not make a
// 2 MiB page resident per layer. Slot bookkeeping is shared by all layers: begin_step() once per step,
// then evict / store / segments per layer.
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

#include "kernels/attention/attention.h"
#include "kernels/huge_pages.h"
#include "runtime/format/status.h"

namespace sure {

struct KvCacheLimits {
  int layers = 24;
  int tokens_per_frame = 0;  // P
  int special = 6;           // tokens kept per evicted frame
  int dim = 1024;            // heads × head_dim, one token's K (or V)
  int heads = 16;            // q8: one scale per token and head
  int scale_frames = 8;      // n
  int window = 64;           // k ≥ 1
  int max_frames = 1024;     // cached frames over the whole stream
  kernels::KvType type = kernels::KvType::f32;
  // One layer's storage serves every layer: for a run of a single step (the full-attention window), where a
  // layer's K/V are dead once its attention ran. Cuts the cache by a factor of `layers`.
  bool share_layers = false;
};

class KvCache {
 public:
  struct Step {
    int frames = 0;
    bool keep = true;
    std::vector<int> slots;  // slot of each frame of the step
    int evict_slot = -1;     // window slot losing its patch tokens this step, or −1
    int memory_index = -1;   // trajectory position receiving its specials
  };

  Status init(const KvCacheLimits& limits);
  // Writes every reserved page, so that what the cache will hold at max_frames is resident (and an
  // out-of-memory happens) now rather than after max_frames kept frames.
  void make_resident();
  void reset();  // forget every frame (allocation kept)

  // Plans one step: `frames` new frames, kept (phase 1, keyframe) or not (non-keyframe; then frames == 1).
  Status begin_step(int frames, bool keep, Step* step);
  // Moves the specials of the evicted frame (if any) into the trajectory memory of `layer`; before store(),
  // which may reuse the evicted frame's slot.
  void evict(int layer, const Step& step);
  // Frame i of the step, layer `layer`: P tokens of K and V (fp32, row stride ld) into its slot.
  void store(int layer, const Step& step, int i, const float* k, const float* v, int64_t ld);
  // The keys the step's queries attend to at `layer`; returns the segment count (≤ max_segments()).
  int segments(int layer, const Step& step, kernels::KvSegment* out) const;
  void end_step(const Step& step);

  int cached_frames() const { return cached_; }  // kept frames so far (the temporal index of the next one)
  int max_segments() const { return limits_.window + 3; }
  kernels::KvType type() const { return limits_.type; }
  const KvCacheLimits& limits() const { return limits_; }
  int64_t bytes() const;         // reserved
  int64_t bytes_in_use() const;  // held by the frames currently cached

 private:
  // K (v = 0) or V (v = 1) of `slot` at `layer`; slot == slots() is the transient slot (every layer).
  uint8_t* slot_ptr(int layer, int slot, int v) const;
  uint8_t* memory_ptr(int layer, int v) const;  // the trajectory memory's K or V at `layer`
  int64_t row_bytes() const {
    return kernels::kv_row_bytes(limits_.type, limits_.heads, limits_.dim / limits_.heads);
  }
  int64_t frame_bytes() const { return static_cast<int64_t>(limits_.tokens_per_frame) * row_bytes(); }
  int64_t memory_bytes_per_layer() const {  // one of K or V
    return static_cast<int64_t>(memory_capacity_) * limits_.special * row_bytes();
  }
  int slots() const { return limits_.scale_frames + limits_.window; }
  // The two buffers: every layer's K and V frame slots plus the transient K | V, and the trajectory memory.
  int64_t frame_buffer_bytes() const {
    return (2 * static_cast<int64_t>(stored_layers()) * slots() + 2) * frame_bytes();
  }
  int64_t memory_buffer_bytes() const {
    return 2 * static_cast<int64_t>(stored_layers()) * memory_bytes_per_layer();
  }
  int stored_layers() const { return limits_.share_layers ? 1 : limits_.layers; }

  KvCacheLimits limits_;
  int memory_capacity_ = 0;              // trajectory frames per layer
  kernels::HugeBuffer<uint8_t> frames_;  // [layer][K | V][slot] P × row, then the transient K | V
  std::unique_ptr<uint8_t[]> memory_;    // [layer][K | V] capacity × special × row
  int scale_frames_ = 0;                 // scale frames cached (slots 0 .. scale_frames_−1)
  std::vector<int> window_;              // window slots, oldest first
  std::vector<int> free_;                // free window slots
  int memory_frames_ = 0;
  int cached_ = 0;
};

// rows tokens of K or V (fp32, row stride ld) into dst (rows of kernels::kv_row_bytes(type, heads, dim /
// heads) bytes) as `type`; q8: each head's values quantised with its own scale (kernels::quantize_q8), the
// row's scales after its values. The one writer of a KV row (this cache and the camera head's).
void put_kv_rows(const float* src, int64_t ld, int rows, int dim, int heads, kernels::KvType type,
                 uint8_t* dst);

}  // namespace sure
