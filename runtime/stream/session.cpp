#include "runtime/stream/session.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#if defined(__GLIBC__)
#include <malloc.h>
#endif

#include "runtime/image/preprocess.h"
#include "runtime/network/pose.h"

namespace sure {
namespace {

// The camera head's cache is q8 beside a q8 KV cache (the small-memory mode: about a quarter of the fp32
// cache's bytes; sizes in docs/precision.md), fp32 otherwise (the head runs fp32 in fp32 and bf16 modes).
kernels::KvType camera_kv(const SessionOptions& o) {
  return kv_type_for(o) == kernels::KvType::q8 ? kernels::KvType::q8 : kernels::KvType::f32;
}

// The K/V of DINO's and the frame blocks' own attention (never stored, so only a matter of speed): q8 in the
// q8 mode with its q8 cache, where every attention then runs on int8 K/V; fp32 otherwise.
kernels::KvType self_kv(const SessionOptions& o) {
  return o.precision == Precision::q8 ? camera_kv(o) : kernels::KvType::f32;
}

}  // namespace

StreamingSession::StreamingSession(const Model& model, int height, int width, const SessionOptions& o)
    : m_(model),
      opt_(o),
      h_(height),
      w_(width),
      ph_(height / model.arch().patch_size),
      pw_(width / model.arch().patch_size),
      P_(model.arch().special_tokens() + ph_ * pw_),
      step_max_(o.scale_frames),
      dino_(model, height, width, &scratch_, self_kv(o)),
      agg_(model, ph_, pw_, o.scale_frames, &scratch_, self_kv(o)),
      cam_(model, o.scale_frames, o.max_frames, camera_kv(o)) {
  const Arch& c = m_.arch();
  input_.resize(static_cast<size_t>(3) * h_ * w_);
  size_step_buffers(step_max_);
  if (m_.sigma_head()) prev_last_.resize(static_cast<size_t>(P_) * 2 * c.embed_dim);
  pending_desc_.assign(step_max_, std::vector<float>(c.dino.embed_dim));
  pending_dino_.assign(step_max_, std::vector<float>());
  dpt_ws_.reserve(m_.depth_head(), ph_, pw_);
}

void StreamingSession::size_step_buffers(int frames) {
  const Arch& c = m_.arch();
  step_max_ = frames;
  const int64_t T = static_cast<int64_t>(step_max_) * P_;
  // Fresh vectors: a smaller size frees the old buffers instead of keeping them as capacity.
  tokens_ = std::vector<float>(T * c.embed_dim);
  for (auto& v : collected_) v = std::vector<float>(T * 2 * c.embed_dim);
  pose_ = std::vector<float>(static_cast<size_t>(step_max_) * 9);
  iters_ = std::vector<float>(static_cast<size_t>(step_max_) * c.camera_head.iterations * 9);
}

void StreamingSession::shrink_to_streaming() {
  size_step_buffers(1);
  scratch_ = BlockScratch{};  // re-made at the larger of one frame's DINO and aggregator steps
  dino_.reserve_scratch();
  agg_.set_max_step(1);
#if defined(__GLIBC__)
  malloc_trim(0);  // the freed buffers' pages back to the system even where malloc kept them in its heap
#endif
}

bool parse_kv_type(std::string_view text, kernels::KvType* out) {
  for (kernels::KvType t : {kernels::KvType::f32, kernels::KvType::bf16, kernels::KvType::q8})
    if (text == kv_type_name(t)) return *out = t, true;
  return false;
}

const char* kv_type_name(kernels::KvType t) {
  return t == kernels::KvType::f32 ? "f32" : t == kernels::KvType::bf16 ? "bf16" : "q8";
}

kernels::KvType kv_type_for(const SessionOptions& o) {
  if (o.kv_type) return *o.kv_type;
  return o.precision == Precision::fp32   ? kernels::KvType::f32
         : o.precision == Precision::bf16 ? kernels::KvType::bf16
                                          : kernels::KvType::q8;
}

Status StreamingSession::create(const Model& model, int height, int width, const SessionOptions& o,
                                std::unique_ptr<StreamingSession>* out) {
  const int p = model.arch().patch_size;
  if (height <= 0 || width <= 0 || height % p != 0 || width % p != 0)
    return Status::Error(strformat(
        "session: image size %dx%d (WxH) is not a positive multiple of the patch size %d", width, height, p));
  if (o.scale_frames < 1 || o.window < 1 || o.keyframe_interval < 1 || o.threads < 1)
    return Status::Error(
        strformat("session: scale frames %d, window %d, keyframe interval %d and threads %d must "
                  "all be at least 1",
                  o.scale_frames, o.window, o.keyframe_interval, o.threads));
  if (o.max_frames < o.scale_frames)
    return Status::Error(
        strformat("session: max_frames %d is below the %d scale frames", o.max_frames, o.scale_frames));
  if (o.precision != model.precision())
    return Status::Error(strformat("session: precision %s but the model was opened with %s",
                                   precision_name(o.precision), precision_name(model.precision())));
  auto s = std::unique_ptr<StreamingSession>(new StreamingSession(model, height, width, o));
  KvCacheLimits l;
  l.layers = model.arch().depth;
  l.tokens_per_frame = s->P_;
  l.special = model.arch().special_tokens();
  l.dim = model.arch().embed_dim;
  l.scale_frames = o.scale_frames;
  l.window = o.window;
  l.max_frames = o.max_frames;
  l.heads = model.arch().num_heads;
  l.type = kv_type_for(o);
  l.share_layers = o.single_step;
  SURE_RETURN_IF_ERROR(s->cache_.init(l));
  if (o.resident) {
    s->cache_.make_resident();
    s->cam_.make_resident();
  }
  *out = std::move(s);
  return Status::Ok();
}

SessionMemory StreamingSession::memory() const {
  SessionMemory m;
  m.kv_cache = cache_.bytes();
  m.kv_cache_in_use = cache_.bytes_in_use();
  m.camera_cache = cam_.cache_bytes();
  m.camera_cache_in_use = cam_.bytes_in_use();
  m.block_scratch = scratch_.bytes();
  m.dino = dino_.bytes();
  m.aggregator = agg_.bytes();
  m.camera_head = cam_.workspace_bytes();
  m.dpt = dpt_ws_.bytes();
  m.sigma = sigma_ws_.bytes();
  m.step = static_cast<int64_t>(input_.size() + tokens_.size() + prev_last_.size() + pose_.size() +
                                iters_.size()) *
           4;
  for (const auto& v : collected_) m.step += static_cast<int64_t>(v.size()) * 4;
  return m;
}

Status StreamingSession::push(const ImageU8& frame, std::vector<FrameOutput>* out, KeyframeChoice kf) {
  if (frame.width != w_ || frame.height != h_)
    return Status::Error(strformat("frame %d is %dx%d (WxH), the session expects %dx%d", pushed_, frame.width,
                                   frame.height, w_, h_));
  to_model_input(frame, input_.data());
  return push_normalized(input_.data(), out, kf);
}

bool StreamingSession::next_is_kept(KeyframeChoice kf) const {
  const int n = opt_.scale_frames, i = pushed_;
  if (i < n || kf == KeyframeChoice::keep) return true;
  if (kf == KeyframeChoice::skip) return false;
  return opt_.keyframe_interval <= 1 || (i - n) % opt_.keyframe_interval == 0;
}

Status StreamingSession::push_normalized(const float* chw, std::vector<FrameOutput>* out, KeyframeChoice kf) {
  if (finished_) return Status::Error("session: push after finish()");
  const Arch& c = m_.arch();
  const int n = opt_.scale_frames;
  const int i = pushed_;
  const bool keep = next_is_kept(kf);
  const int slot = i < n ? buffered_ : 0;
  // Embed: special tokens (variants from the frame's index among cached frames) + DINO patch tokens.
  const int g = i < n ? i : cache_.cached_frames();
  float* tok = tokens_.data() + static_cast<int64_t>(slot) * P_ * c.embed_dim;
  special_tokens(m_, g, n, tok);
  dino_.forward(chw, tok + static_cast<int64_t>(c.special_tokens()) * c.embed_dim, c.embed_dim,
                pending_desc_[slot].data(), opt_.threads);
  if (opt_.keep_intermediates)
    pending_dino_[slot].assign(tok + static_cast<int64_t>(c.special_tokens()) * c.embed_dim,
                               tok + static_cast<int64_t>(P_) * c.embed_dim);
  ++pushed_;
  if (i < n) {
    ++buffered_;
    if (buffered_ < n) return Status::Ok();
    buffered_ = 0;
    SURE_RETURN_IF_ERROR(run_step(n, true, out));
    // Streaming from here: one frame per step. A resident session keeps its phase-1 buffers (its memory
    // stays what create() took, and a restart's phase 1 finds the same again).
    if (!opt_.single_step && !opt_.resident && n > 1) shrink_to_streaming();
    return Status::Ok();
  }
  return run_step(1, keep, out);
}

Status StreamingSession::finish(std::vector<FrameOutput>* out) {
  if (finished_) return Status::Ok();
  finished_ = true;
  if (buffered_ > 0) {
    const int frames = buffered_;
    buffered_ = 0;
    SURE_RETURN_IF_ERROR(run_step(frames, true, out));
  }
  for (auto& f : held_) out->push_back(std::move(f));  // frame 0 without a frame 1: no σ
  held_.clear();
  return Status::Ok();
}

// A frame whose pose, depth or confidence holds NaN/Inf stops the stream: corrupt weights (a model file with
// NaN/Inf weights, a flipped bit in a version 1 file) must not become a silent garbage output.
Status StreamingSession::check_finite(const FrameOutput& f) {
  const auto finite = [](const float* p, size_t n) {
    for (size_t i = 0; i < n; ++i)
      if (!std::isfinite(p[i])) return false;
    return true;
  };
  const char* what = !finite(f.pose_enc.data(), f.pose_enc.size()) || !finite(f.c2w.data(), f.c2w.size())
                         ? "pose"
                     : !finite(f.depth.data(), f.depth.size())           ? "depth"
                     : !finite(f.depth_conf.data(), f.depth_conf.size()) ? "depth confidence"
                                                                         : nullptr;
  if (!what) return Status::Ok();
  model_fault_ = true;
  return Status::Error(
      strformat("frame %d: the model's %s output is not finite (NaN/Inf): the weights of %s "
                "are corrupt (check with surew verify)",
                f.index, what, m_.weights().path().c_str()));
}

Status StreamingSession::run_step(int S, bool keep, std::vector<FrameOutput>* out) {
  const Arch& c = m_.arch();
  const int C = c.embed_dim, I = c.camera_head.iterations;
  const int64_t fstride = static_cast<int64_t>(P_) * 2 * C;  // one frame in a collected buffer
  std::vector<std::vector<float>> tokens_in;
  if (opt_.keep_intermediates)
    for (int s = 0; s < S; ++s)
      tokens_in.emplace_back(tokens_.data() + static_cast<int64_t>(s) * P_ * C,
                             tokens_.data() + static_cast<int64_t>(s + 1) * P_ * C);

  float* const collected[4] = {collected_[0].data(), collected_[1].data(), collected_[2].data(),
                               collected_[3].data()};
  SURE_RETURN_IF_ERROR(agg_.forward(S, tokens_.data(), keep, cache_, collected, opt_.threads));
  // The camera head reads the camera token (row 0) of each frame's last collected layer.
  SURE_RETURN_IF_ERROR(
      cam_.forward(S, collected_[3].data(), fstride, keep, pose_.data(), iters_.data(), opt_.threads));

  const FlowSigmaHead* sigma = m_.sigma_head();
  for (int s = 0; s < S; ++s) {
    FrameOutput f;
    f.index = pushed_ - S + s;
    f.keyframe = keep;
    std::copy(pose_.begin() + s * 9, pose_.begin() + s * 9 + 9, f.pose_enc.begin());
    f.pose_enc_iters.assign(iters_.begin() + static_cast<int64_t>(s) * I * 9,
                            iters_.begin() + static_cast<int64_t>(s + 1) * I * 9);
    decode_pose(f.pose_enc.data(), h_, w_, f.c2w.data(), f.K.data());
    std::copy(f.c2w.begin(), f.c2w.end(), f.world_c2w.begin());
    const float* layers[4];
    for (int j = 0; j < 4; ++j) layers[j] = collected_[j].data() + s * fstride;
    f.depth.resize(static_cast<size_t>(h_) * w_);
    f.depth_conf.resize(f.depth.size());
    m_.depth_head().forward(layers, ph_, pw_, dpt_ws_, f.depth.data(), f.depth_conf.data(), opt_.threads);
    if (sigma && f.index >= 1) {
      const float* last_tm1 = s > 0 ? layers[3] - fstride : prev_last_.data();
      f.sigma_logvar.resize(2 * f.depth.size());
      sigma->forward(layers, last_tm1, ph_, pw_, sigma_ws_, f.sigma_logvar.data(), opt_.threads);
    }
    SURE_RETURN_IF_ERROR(check_finite(f));
    f.descriptor = pending_desc_[s];
    if (opt_.keep_intermediates) {
      f.dino_patch_tokens = pending_dino_[s];
      f.tokens_in = std::move(tokens_in[s]);
      for (int j = 0; j < 4; ++j) f.agg_out[j].assign(layers[j], layers[j] + fstride);
    }
    emit(std::move(f), out);
  }
  if (sigma) {
    const float* last = collected_[3].data() + (S - 1) * fstride;
    std::copy(last, last + fstride, prev_last_.begin());
  }
  return Status::Ok();
}

void StreamingSession::emit(FrameOutput&& f, std::vector<FrameOutput>* out) {
  if (!m_.sigma_head()) {
    out->push_back(std::move(f));
    return;
  }
  if (f.index == 0) {  // σ needs frame t−1: frame 0 waits for frame 1's per-channel median
    held_.push_back(std::move(f));
    return;
  }
  if (f.index == 1 && !held_.empty()) {
    const size_t hw = f.depth.size();
    FrameOutput& f0 = held_.front();
    f0.sigma_logvar.resize(2 * hw);
    std::vector<float> tmp(hw);
    for (int ch = 0; ch < 2; ++ch) {
      std::copy(f.sigma_logvar.begin() + ch * hw, f.sigma_logvar.begin() + (ch + 1) * hw, tmp.begin());
      const size_t mid = (hw - 1) / 2;  // torch.median: the lower middle value
      std::nth_element(tmp.begin(), tmp.begin() + mid, tmp.end());
      std::fill(f0.sigma_logvar.begin() + ch * hw, f0.sigma_logvar.begin() + (ch + 1) * hw, tmp[mid]);
    }
    out->push_back(std::move(f0));
    held_.clear();
  }
  out->push_back(std::move(f));
}

}  // namespace sure
