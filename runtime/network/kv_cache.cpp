#include "runtime/network/kv_cache.h"

#include <algorithm>
#include <cstring>

#include "kernels/gemm/gemm.h"

namespace sure {

Status KvCache::init(const KvCacheLimits& l) {
  if (l.tokens_per_frame <= l.special || l.scale_frames < 1 || l.window < 1 || l.max_frames < 1 ||
      l.layers < 1 || l.heads < 1 || l.dim % l.heads != 0)
    return Status::Error(strformat("kv cache: bad limits (P %d, n %d, k %d, max frames %d)",
                                   l.tokens_per_frame, l.scale_frames, l.window, l.max_frames));
  limits_ = l;
  memory_capacity_ = std::max(0, l.max_frames - l.scale_frames - l.window) + 1;
  const int64_t frame_bytes = static_cast<int64_t>(l.tokens_per_frame) * row_bytes();
  const int64_t mem_bytes = static_cast<int64_t>(memory_capacity_) * l.special * row_bytes();
  k_.clear();
  v_.clear();
  mem_k_.clear();
  mem_v_.clear();
  for (int i = 0; i < stored_layers(); ++i) {
    // Uninitialised (the pages are only touched when a frame is written), on 2 MiB pages where possible.
    k_.push_back(kernels::make_huge_buffer<uint8_t>(slots() * frame_bytes));
    v_.push_back(kernels::make_huge_buffer<uint8_t>(slots() * frame_bytes));
    mem_k_.push_back(kernels::make_huge_buffer<uint8_t>(mem_bytes));
    mem_v_.push_back(kernels::make_huge_buffer<uint8_t>(mem_bytes));
    if (!k_.back() || !v_.back() || !mem_k_.back() || !mem_v_.back())
      return Status::Error(strformat("kv cache: out of memory (%lld bytes per layer)",
                                     static_cast<long long>(2 * (slots() * frame_bytes + mem_bytes))));
  }
  reset();
  return Status::Ok();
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

int64_t KvCache::bytes() const {
  const int64_t frame = static_cast<int64_t>(limits_.tokens_per_frame) * row_bytes();
  const int64_t mem = static_cast<int64_t>(memory_capacity_) * limits_.special * row_bytes();
  return 2 * static_cast<int64_t>(stored_layers()) * (slots() * frame + mem);
}

int64_t KvCache::bytes_in_use() const {
  const int64_t frame = static_cast<int64_t>(limits_.tokens_per_frame) * row_bytes();
  const int64_t mem = static_cast<int64_t>(memory_frames_) * limits_.special * row_bytes();
  return 2 * static_cast<int64_t>(stored_layers()) *
         ((scale_frames_ + static_cast<int64_t>(window_.size())) * frame + mem);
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
    if (free_.empty()) return Status::Error("kv cache: no free window slot");
    st->slots.push_back(free_.back());
    if (keep) ++window_after;
  }
  if (window_after > limits_.window) {
    st->evict_slot = window_.front();
    st->memory_index = memory_frames_;
    if (memory_frames_ + 1 > memory_capacity_)
      return Status::Error("kv cache: trajectory memory full (raise max_frames)");
  }
  return Status::Ok();
}

const uint8_t* KvCache::slot_ptr(const kernels::HugeBuffer<uint8_t>& base, int slot) const {
  return base.get() + static_cast<int64_t>(slot) * limits_.tokens_per_frame * row_bytes();
}

namespace {
// rows tokens of K or V (fp32, row stride ld) into dst (rows of row_bytes), as `type`; q8: each head's values
// quantised with its own scale (kernels::quantize_q8), the row's scales after its values.
void put(const float* src, int64_t ld, int rows, int dim, int heads, kernels::KvType type, uint8_t* dst) {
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
}  // namespace

void KvCache::store(int layer, const Step& st, int i, const float* k, const float* v, int64_t ld) {
  layer = store_index(layer);
  const int slot = st.slots[i];
  put(k, ld, limits_.tokens_per_frame, limits_.dim, limits_.heads, limits_.type,
      const_cast<uint8_t*>(slot_ptr(k_[layer], slot)));
  put(v, ld, limits_.tokens_per_frame, limits_.dim, limits_.heads, limits_.type,
      const_cast<uint8_t*>(slot_ptr(v_[layer], slot)));
}

void KvCache::evict(int layer, const Step& st) {
  if (st.evict_slot < 0) return;
  layer = store_index(layer);
  const int64_t n = static_cast<int64_t>(limits_.special) * row_bytes();
  std::memcpy(mem_k_[layer].get() + st.memory_index * n, slot_ptr(k_[layer], st.evict_slot), n);
  std::memcpy(mem_v_[layer].get() + st.memory_index * n, slot_ptr(v_[layer], st.evict_slot), n);
}

int KvCache::segments(int layer, const Step& st, kernels::KvSegment* out) const {
  // Token stride in elements (q8: bytes, the values and the scales of a row).
  const int P = limits_.tokens_per_frame;
  const int64_t C = limits_.type == kernels::KvType::q8 ? row_bytes() : limits_.dim;
  layer = store_index(layer);
  int n = 0;
  auto frame_seg = [&](int slot, int64_t frames) {
    out[n++] = kernels::KvSegment{slot_ptr(k_[layer], slot), slot_ptr(v_[layer], slot), frames * P, C};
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
    out[n++] = kernels::KvSegment{mem_k_[layer].get(), mem_v_[layer].get(),
                                  static_cast<int64_t>(mem) * limits_.special, C};
  return n;
}

void KvCache::end_step(const Step& st) {
  if (!st.keep) return;
  for (int s : st.slots) {
    if (s < limits_.scale_frames) {
      scale_frames_ = std::max(scale_frames_, s + 1);
    } else {
      free_.pop_back();
      window_.push_back(s);
    }
  }
  if (st.evict_slot >= 0) {
    window_.erase(window_.begin());
    free_.push_back(st.evict_slot);
    ++memory_frames_;
  }
  cached_ += st.frames;
}

}  // namespace sure
