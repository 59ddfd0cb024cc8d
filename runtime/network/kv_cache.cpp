#include "runtime/network/kv_cache.h"

#include <algorithm>
#include <cstring>
#include <new>

#include "kernels/gemm/gemm.h"

namespace sure {

Status KvCache::init(const KvCacheLimits& l) {
  if (l.tokens_per_frame <= l.special || l.scale_frames < 1 || l.window < 1 || l.max_frames < 1 ||
      l.layers < 1 || l.heads < 1 || l.dim % l.heads != 0)
    return Status::Error(strformat("kv cache: bad limits (P %d, n %d, k %d, max frames %d)",
                                   l.tokens_per_frame, l.scale_frames, l.window, l.max_frames));
  limits_ = l;
  memory_capacity_ = std::max(0, l.max_frames - l.scale_frames - l.window) + 1;
  const int64_t frames = frame_buffer_bytes(), memory = memory_buffer_bytes();
  // Uninitialised: the pages are only touched when a frame is written.
  frames_ = kernels::make_huge_buffer<uint8_t>(frames);
  memory_.reset(new (std::nothrow) uint8_t[memory]);
  if (!frames_ || !memory_)
    return Status::Error(
        strformat("kv cache: out of memory (%lld bytes)", static_cast<long long>(frames + memory)));
  reset();
  return Status::Ok();
}

void KvCache::make_resident() {
  std::memset(frames_.get(), 0, static_cast<size_t>(frame_buffer_bytes()));
  std::memset(memory_.get(), 0, static_cast<size_t>(memory_buffer_bytes()));
}

void KvCache::reset() {
  scale_frames_ = 0;
  memory_frames_ = 0;
  cached_ = 0;
  window_.clear();
  free_.clear();
  for (int s = slots() - 1; s >= limits_.scale_frames; --s)
    free_.push_back(s);  // pop_back gives the lowest first
}

uint8_t* KvCache::slot_ptr(int layer, int slot, int v) const {
  const int64_t layer_index = limits_.share_layers ? 0 : layer;
  const int64_t index =
      slot == slots() ? 2 * stored_layers() * slots() + v : (2 * layer_index + v) * slots() + slot;
  return frames_.get() + index * frame_bytes();
}

uint8_t* KvCache::memory_ptr(int layer, int v) const {
  const int64_t layer_index = limits_.share_layers ? 0 : layer;
  return memory_.get() + (2 * layer_index + v) * memory_bytes_per_layer();
}

int64_t KvCache::bytes() const {
  return frame_buffer_bytes() + memory_buffer_bytes();
}

int64_t KvCache::bytes_in_use() const {
  const int64_t mem = static_cast<int64_t>(memory_frames_) * limits_.special * row_bytes();
  return 2 * static_cast<int64_t>(stored_layers()) *
         ((scale_frames_ + static_cast<int64_t>(window_.size())) * frame_bytes() + mem);
}

Status KvCache::begin_step(int frames, bool keep, Step* st) {
  if (limits_.share_layers && cached_ > 0)
    return Status::Error("kv cache: a shared-layer cache runs one step only");
  *st = Step{};
  st->frames = frames;
  st->keep = keep;
  if (frames < 1) return Status::Error("kv cache: empty step");
  if (!keep && frames != 1) return Status::Error("kv cache: a step that is not kept must be a single frame");
  if (keep && cached_ + frames > limits_.max_frames)
    return Status::Error(strformat("kv cache: %d cached frames would exceed the limit of %d",
                                   cached_ + frames, limits_.max_frames));
  int window_after = static_cast<int>(window_.size());
  if (keep && scale_frames_ < limits_.scale_frames) {  // phase 1: the step's frames become scale frames
    if (scale_frames_ + frames > limits_.scale_frames)
      return Status::Error(strformat("kv cache: %d frames exceed the %d scale-frame slots",
                                     scale_frames_ + frames, limits_.scale_frames));
    for (int i = 0; i < frames; ++i) st->slots.push_back(scale_frames_ + i);
  } else {
    if (frames != 1) return Status::Error("kv cache: window frames come one per step");
    if (keep) ++window_after;
    // A full window: the new frame takes the evicted frame's slot (free_ is empty then).
    st->slots.push_back(!keep ? slots() : window_after > limits_.window ? window_.front() : free_.back());
  }
  if (window_after > limits_.window) {
    st->evict_slot = window_.front();
    st->memory_index = memory_frames_;
    if (memory_frames_ + 1 > memory_capacity_)
      return Status::Error("kv cache: trajectory memory full (raise max_frames)");
  }
  return Status::Ok();
}

void put_kv_rows(const float* src, int64_t ld, int rows, int dim, int heads, kernels::KvType type,
                 uint8_t* dst) {
  const int64_t row = kernels::kv_row_bytes(type, heads, dim / heads);
  for (int r = 0; r < rows; ++r) {
    const float* x = src + r * ld;
    uint8_t* d = dst + r * row;
    if (type == kernels::KvType::f32) {
      std::memcpy(d, x, 4 * dim);
    } else if (type == kernels::KvType::bf16) {
      kernels::f32_to_bf16_n(x, reinterpret_cast<uint16_t*>(d), dim);
    } else {
      const int hd = dim / heads;
      for (int h = 0; h < heads; ++h) {
        const float s = kernels::quantize_q8(x + h * hd, hd, reinterpret_cast<int8_t*>(d) + h * hd);
        std::memcpy(d + dim + 4 * h, &s, 4);
      }
    }
  }
}

void KvCache::store(int layer, const Step& st, int i, const float* k, const float* v, int64_t ld) {
  const int slot = st.slots[i];
  put_kv_rows(k, ld, limits_.tokens_per_frame, limits_.dim, limits_.heads, limits_.type,
              slot_ptr(layer, slot, 0));
  put_kv_rows(v, ld, limits_.tokens_per_frame, limits_.dim, limits_.heads, limits_.type,
              slot_ptr(layer, slot, 1));
}

void KvCache::evict(int layer, const Step& st) {
  if (st.evict_slot < 0) return;
  const int64_t n = static_cast<int64_t>(limits_.special) * row_bytes();
  for (int v = 0; v < 2; ++v)
    std::memcpy(memory_ptr(layer, v) + st.memory_index * n, slot_ptr(layer, st.evict_slot, v), n);
}

int KvCache::segments(int layer, const Step& st, kernels::KvSegment* out) const {
  const int P = limits_.tokens_per_frame;
  const int64_t C = kernels::kv_ld_token(limits_.type, limits_.heads, limits_.dim / limits_.heads);
  int n = 0;
  auto frame_seg = [&](int slot, int64_t frames) {
    out[n++] = kernels::KvSegment{slot_ptr(layer, slot, 0), slot_ptr(layer, slot, 1), frames * P, C};
  };
  // Scale frames (contiguous slots), including this step's.
  int scale_frames = scale_frames_;
  for (int s : st.slots)
    if (st.keep && s < limits_.scale_frames) scale_frames = std::max(scale_frames, s + 1);
  if (scale_frames > 0) frame_seg(0, scale_frames);
  // Window frames still visible, then this step's own window frame.
  for (int s : window_)
    if (s != st.evict_slot) frame_seg(s, 1);
  for (int s : st.slots)
    if (s >= limits_.scale_frames) frame_seg(s, 1);
  // Trajectory memory (this step's evicted frame included).
  const int mem = memory_frames_ + (st.evict_slot >= 0 ? 1 : 0);
  if (mem > 0)
    out[n++] = kernels::KvSegment{memory_ptr(layer, 0), memory_ptr(layer, 1),
                                  static_cast<int64_t>(mem) * limits_.special, C};
  return n;
}

void KvCache::end_step(const Step& st) {
  if (!st.keep) return;
  if (st.evict_slot >= 0) {
    window_.erase(window_.begin());
    free_.push_back(st.evict_slot);
    ++memory_frames_;
  }
  for (int s : st.slots) {
    if (s < limits_.scale_frames) {
      scale_frames_ = std::max(scale_frames_, s + 1);
    } else {
      free_.erase(std::find(free_.begin(), free_.end(), s));
      window_.push_back(s);
    }
  }
  cached_ += st.frames;
}

}  // namespace sure
