#include "runtime/stream/windowed_stream.h"

#include <algorithm>
#include <cmath>

#include "runtime/stream/c2w.h"

namespace sure {

Status WindowedStream::create(const Model& model, int height, int width, const SessionOptions& options,
                              std::unique_ptr<WindowedStream>* out) {
  if (options.max_frames <= options.scale_frames)
    return Status::Error(
        strformat("windowed stream: %d kept frames per session do not exceed %d scale frames",
                  options.max_frames, options.scale_frames));
  std::unique_ptr<WindowedStream> s(new WindowedStream(model, options));
  SURE_RETURN_IF_ERROR(StreamingSession::create(model, height, width, options, &s->session_));
  *out = std::move(s);
  return Status::Ok();
}

Status WindowedStream::push(const ImageU8& frame, std::vector<FrameOutput>* out, KeyframeChoice kf) {
  std::vector<FrameOutput> outs;
  const bool kept = session_->next_is_kept(kf);
  if (kept && !session_->has_room()) SURE_RETURN_IF_ERROR(restart(&outs));
  SURE_RETURN_IF_ERROR(session_->push(frame, &outs, kf));
  if (kept) pending_.emplace_back(pushed_, frame);
  ++pushed_;
  collect(&outs, out);
  return Status::Ok();
}

Status WindowedStream::finish(std::vector<FrameOutput>* out) {
  std::vector<FrameOutput> outs;
  SURE_RETURN_IF_ERROR(session_->finish(&outs));
  collect(&outs, out);
  return Status::Ok();
}

// The kept-frame budget is reached: a new session, re-anchored on the last n kept frames (their outputs
// arrive in `outs` now or with the next push, and align the new segment: add_overlap).
Status WindowedStream::restart(std::vector<FrameOutput>* outs) {
  if (static_cast<int>(anchors_.size()) != opt_.scale_frames)
    return Status::Error("windowed restart: fewer kept frames than scale frames");
  StreamRestart r;
  r.at = pushed_;
  r.kept_before = session_->kept_frames();
  for (const Anchor& a : anchors_) r.overlap.push_back(a.pos);
  restarts_.push_back(r);
  const int h = session_->height(), w = session_->width();
  session_.reset();  // the old caches go before the new ones are reserved
  SURE_RETURN_IF_ERROR(StreamingSession::create(m_, h, w, opt_, &session_));
  seg_base_ = pushed_;
  seg_overlap_ = opt_.scale_frames;
  overlap_out_.clear();
  for (const Anchor& a : anchors_) SURE_RETURN_IF_ERROR(session_->push(a.img, outs));
  return Status::Ok();
}

// The session's outputs, in order: overlap frames align the segment, the others are mapped onto the stream
// and emitted; a kept frame becomes an anchor.
void WindowedStream::collect(std::vector<FrameOutput>* outs, std::vector<FrameOutput>* out) {
  for (FrameOutput& fo : *outs) {
    if (fo.index < seg_overlap_) {
      add_overlap(std::move(fo));
      continue;
    }
    fo.index = seg_base_ + fo.index - seg_overlap_;
    map_to_stream(&fo);
    if (fo.keyframe) {
      while (!pending_.empty() && pending_.front().first < fo.index) pending_.pop_front();
      Anchor a{fo.index, {}, fo.world_c2w, fo.depth};
      if (!pending_.empty() && pending_.front().first == fo.index) {
        a.img = std::move(pending_.front().second);
        pending_.pop_front();
      }
      anchors_.push_back(std::move(a));
      if (static_cast<int>(anchors_.size()) > opt_.scale_frames) anchors_.pop_front();
    }
    out->push_back(std::move(fo));
  }
}

// A new session's output for an overlap frame; with the last one, the segment's Sim(3) (the official window
// alignment, windowed_stream.h).
void WindowedStream::add_overlap(FrameOutput&& fo) {
  overlap_out_.push_back(std::move(fo));
  if (static_cast<int>(overlap_out_.size()) < seg_overlap_) return;
  const Eigen::Isometry3d Ta = c2w_isometry(anchors_.back().c2w);
  const Eigen::Isometry3d Tb = c2w_isometry(overlap_out_.back().world_c2w);
  std::vector<float> ratio;
  for (int k = 0; k < seg_overlap_; ++k) {
    const std::vector<float>& da = anchors_[k].depth;
    const std::vector<float>& db = overlap_out_[k].depth;
    for (size_t p = 0; p < da.size() && p < db.size(); ++p)
      if (std::isfinite(da[p]) && std::isfinite(db[p]) && std::abs(db[p]) > 1e-7f)
        ratio.push_back(da[p] / db[p]);
  }
  double s = 1.0;
  if (!ratio.empty()) {
    const size_t mid = (ratio.size() - 1) / 2;  // torch.median: the lower middle value
    std::nth_element(ratio.begin(), ratio.begin() + mid, ratio.end());
    s = std::clamp(static_cast<double>(ratio[mid]), 1e-3, 1e3);
  }
  const Eigen::Matrix3d R = Ta.linear() * Tb.linear().transpose();
  const Eigen::Vector3d t = Ta.translation() - s * (R * Tb.translation());
  seg_.s = s;
  for (int i = 0; i < 9; ++i) seg_.R[i] = R(i / 3, i % 3);
  for (int i = 0; i < 3; ++i) seg_.t[i] = t[i];
  restarts_.back().scale = s;
  overlap_out_.clear();
}

// An emitted frame of the current segment, in the segment's frame: world_c2w, c2w and depth in the stream's.
void WindowedStream::map_to_stream(FrameOutput* fo) const {
  if (restarts_.empty()) return;  // the first segment is the stream's world
  Eigen::Matrix3d R;
  for (int i = 0; i < 9; ++i) R(i / 3, i % 3) = seg_.R[i];
  const Eigen::Vector3d t(seg_.t[0], seg_.t[1], seg_.t[2]);
  const Eigen::Isometry3d Tb = c2w_isometry(fo->world_c2w);
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = R * Tb.linear();
  T.translation() = seg_.s * (R * Tb.translation()) + t;
  fo->world_c2w = isometry_c2w(T);
  for (int i = 0; i < 12; ++i) fo->c2w[i] = static_cast<float>(fo->world_c2w[i]);
  if (seg_.s != 1.0)
    for (float& d : fo->depth) d = static_cast<float>(d * seg_.s);
}

}  // namespace sure
