#include "apps/suremap/sources/source_backbone.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>

#include "apps/suremap/common/cli_util.h"
#include "apps/suremap/common/json_builder.h"
#include "surecore/io/atomic_file.h"

namespace sure::app {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

Eigen::Isometry3d ToIsometry(const std::array<float, 12>& c2w) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) T.linear()(r, c) = c2w[4 * r + c];
    T.translation()[r] = c2w[4 * r + 3];
  }
  return T;
}

core::Pinhole ToPinhole(const std::array<float, 9>& K) {
  return {K[0], K[4], K[2], K[5]};
}

}  // namespace

std::string BackboneSource::RestartsJson() const {
  std::vector<std::string> items;
  for (const Restart& r : restarts_) {
    std::vector<std::string> overlap;
    for (int p : r.overlap) overlap.push_back(std::to_string(numbers_[p]));
    items.push_back(Json()
                        .integer("at_frame", numbers_[r.at])
                        .integer("kept_before", r.kept_before)
                        .raw("overlap_frames", JsonArray(overlap))
                        .num("scale", r.scale)
                        .done());
  }
  return JsonArray(items);
}

Status BackboneSource::Open(const Model& model, const std::string& model_path,
                            std::unique_ptr<FrameReader> reader, const PreprocessOptions& pre,
                            const SessionOptions& so, SigmaSource sigma,
                            std::unique_ptr<BackboneSource>* out) {
  std::unique_ptr<BackboneSource> s(new BackboneSource(model, pre));
  s->model_path_ = model_path;
  s->reader_ = std::move(reader);
  s->so_ = so;
  s->sigma_ = sigma;
  s->keyframer_ = KvKeyframer(so.keyframe_interval, s->reader_->frames());
  s->so_.keyframe_interval = s->keyframer_.session_interval();
  bool end = false;
  SURE_RETURN_IF_ERROR(s->ReadFrame(&s->first_, &end));
  if (end) return Status::Error("no frames in the input");
  SURE_RETURN_IF_ERROR(
      StreamingSession::create(model, s->first_.height, s->first_.width, s->so_, &s->session_));
  *out = std::move(s);
  return Status::Ok();
}

// The next input frame, preprocessed; its input number is appended to numbers_.
Status BackboneSource::ReadFrame(ImageU8* img, bool* end) {
  ImageU8 raw;
  int number = 0;
  std::string name;
  SURE_RETURN_IF_ERROR(reader_->Next(&raw, &number, &name, end));
  if (*end) return Status::Ok();
  SURE_RETURN_IF_ERROR(pre_.process(raw, name, img));
  numbers_.push_back(number);
  return Status::Ok();
}

void BackboneSource::RequestStop() {
  stopping_ = true;
  reader_->Stop();
}

std::string BackboneSource::uncertainty_source() const {
  return sigma_ == SigmaSource::head          ? "head (FlowSigmaHead)"
         : sigma_ == SigmaSource::consistency ? "consistency (depth-reprojection residuals)"
                                              : "none (unit weights)";
}

std::string BackboneSource::DescribeJson() const {
  return Json()
      .str("model", model_path_)
      .integer("scale_frames", so_.scale_frames)
      .integer("kv_window", so_.window)
      .integer("kv_keyframe_interval", so_.keyframe_interval)
      .str("kv_keyframe_rule", keyframer_.rule())
      .integer("kv_kept_frames", session_->kept_frames())
      .str("precision", precision_name(so_.precision))
      .integer("threads", so_.threads)
      .integer("session_bytes", session_->memory_bytes())
      .integer("kv_max_frames", so_.max_frames)
      .raw("restarts", RestartsJson())
      .str("images", reader_->describe())
      .integer("dropped_frames", reader_->dropped())
      .done();
}

// One frame through the session (phase 1 emits its n frames at once: their time is shared); at the end of
// the input (or its first malformed frame, or a stop), the frames the session still holds.
Status BackboneSource::Next(std::vector<SourceFrame>* out, bool* done) {
  std::vector<FrameOutput> outs;
  const auto b0 = Clock::now();
  ImageU8 img;
  bool end = stopping_;
  input_fault_ = true;
  if (next_ == 0) {
    img = std::move(first_);
  } else if (!end) {
    if (Status st = ReadFrame(&img, &end); !st.ok()) {
      if (reader_->files()) return st;  // a listed image that fails: a failure (outputs.h), not an end
      end_status_ = st;                 // a malformed stream: the frames before it are streamed and written
      end = true;
    }
  }
  input_fault_ = false;
  if (!end) {
    held_[next_] = img;
    const KeyframeChoice kf = keyframer_.Next(next_);
    if (session_->next_is_kept(kf) && !session_->has_room()) SURE_RETURN_IF_ERROR(StartSegment(&outs));
    if (Status st = session_->push(img, &outs, kf); !st.ok()) {
      input_fault_ = session_->model_fault();  // a corrupt model file is bad input
      return st;
    }
    ++next_;
  } else {
    if (Status st = session_->finish(&outs); !st.ok()) {
      input_fault_ = session_->model_fault();
      return st;
    }
    *done = true;
  }
  const double ms = std::chrono::duration<double, std::milli>(Clock::now() - b0).count();
  for (FrameOutput& fo : outs) {
    if (fo.index < seg_overlap_)
      AddOverlap(fo);
    else
      out->push_back(Convert(fo, ms / static_cast<double>(outs.size())));
  }
  return Status::Ok();
}

// The kept-frame budget is reached: a new session, re-anchored on the last n kept frames (their outputs
// arrive in `outs` and align the new segment, AddOverlap).
Status BackboneSource::StartSegment(std::vector<FrameOutput>* outs) {
  if (static_cast<int>(anchors_.size()) != so_.scale_frames)
    return Status::Error("windowed restart: fewer kept frames than scale frames");
  Restart r;
  r.at = next_;
  r.kept_before = session_->kept_frames();
  for (const Anchor& a : anchors_) r.overlap.push_back(a.pos);
  restarts_.push_back(r);
  const int h = session_->height(), w = session_->width();
  session_.reset();  // the old caches go before the new ones are reserved
  SURE_RETURN_IF_ERROR(StreamingSession::create(model_, h, w, so_, &session_));
  seg_base_ = next_;
  seg_overlap_ = so_.scale_frames;
  overlap_out_.clear();
  for (const Anchor& a : anchors_) SURE_RETURN_IF_ERROR(session_->push(a.img, outs));
  return Status::Ok();
}

// A new session's output for overlap frame fo.index; with the last one, the segment's Sim(3) (official
// window alignment, source_backbone.h).
void BackboneSource::AddOverlap(const FrameOutput& fo) {
  overlap_out_.emplace_back(ToIsometry(fo.c2w), fo.depth);
  if (static_cast<int>(overlap_out_.size()) < seg_overlap_) return;
  const Eigen::Isometry3d& Ta = anchors_.back().world_T_cam;
  const Eigen::Isometry3d& Tb = overlap_out_.back().first;
  std::vector<float> ratio;
  for (int k = 0; k < seg_overlap_; ++k) {
    const std::vector<float>& da = anchors_[k].depth;
    const std::vector<float>& db = overlap_out_[k].second;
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
  seg_s_ = s;
  seg_T_.linear() = Ta.linear() * Tb.linear().transpose();
  seg_T_.translation() = Ta.translation() - s * (seg_T_.linear() * Tb.translation());
  restarts_.back().scale = s;
  overlap_out_.clear();
}

SourceFrame BackboneSource::Convert(FrameOutput& fo, double ms) {
  const int pos = seg_base_ + fo.index - seg_overlap_;  // stream position
  SourceFrame sf;
  sf.index = numbers_[pos];
  sf.source_ms = ms;
  StreamFrame& f = sf.frame;
  const Eigen::Isometry3d Tb = ToIsometry(fo.c2w);  // in the segment's frame: mapped by its Sim(3)
  f.world_T_cam.linear() = seg_T_.linear() * Tb.linear();
  f.world_T_cam.translation() = seg_s_ * (seg_T_.linear() * Tb.translation()) + seg_T_.translation();
  f.K = ToPinhole(fo.K);
  f.w = session_->width();
  f.h = session_->height();
  f.depth = std::move(fo.depth);
  if (seg_s_ != 1.0)
    for (float& d : f.depth) d = static_cast<float>(d * seg_s_);
  const size_t hw = f.depth.size();
  if (sigma_ == SigmaSource::head && fo.sigma_logvar.size() == 2 * hw) {
    f.log_var_u.assign(fo.sigma_logvar.begin(), fo.sigma_logvar.begin() + hw);
    f.log_var_v.assign(fo.sigma_logvar.begin() + hw, fo.sigma_logvar.end());
  } else if (sigma_ == SigmaSource::consistency) {
    consistency_.Next(f.depth, f.K, f.w, f.h, f.world_T_cam, &f.log_var_u);
    f.log_var_v = f.log_var_u;
  }
  f.rgb = held_.at(pos).rgb;
  f.descriptor = std::move(fo.descriptor);
  keyframer_.Observe(pos, f.world_T_cam, f.K, f.w, f.h, f.depth, fo.keyframe);
  if (fo.keyframe) {
    anchors_.push_back({pos, held_.at(pos), f.world_T_cam, f.depth});
    if (static_cast<int>(anchors_.size()) > so_.scale_frames) anchors_.pop_front();
  }
  return sf;
}

WindowTask BackboneSource::PrepareWindow(const WindowRequest& r) {
  std::vector<ImageU8> frames;
  std::vector<int> ids;
  if (r.is_loop()) {  // loop windows re-read their (old) frames from disk
    for (int id : r.frames) {
      ImageU8 raw, im;
      if (reader_->Reread(numbers_[id], &raw) && pre_.process(raw, "", &im).ok())
        frames.push_back(std::move(im)), ids.push_back(id);
    }
  } else {
    for (int id : r.frames)  // a keyframe whose image is gone (never expected) is left out of the window
      if (auto it = held_.find(id); it != held_.end()) frames.push_back(it->second), ids.push_back(id);
  }
  WindowOptions wo;
  wo.threads = so_.threads;
  wo.precision = so_.precision;
  return [&model = model_, wo, frames = std::move(frames), ids](WindowPrediction* w) -> Status {
    if (ids.size() < 2) return Status::Ok();
    std::vector<const ImageU8*> ptrs;
    for (const ImageU8& im : frames) ptrs.push_back(&im);
    std::vector<FrameOutput> wout;
    SURE_RETURN_IF_ERROR(run_window(model, ptrs, wo, &wout));
    w->name = "window_" + std::to_string(ids.back());
    w->frames = ids;
    w->w = frames[0].width;
    w->h = frames[0].height;
    for (const FrameOutput& f : wout) {
      w->world_T_cam.push_back(ToIsometry(f.c2w));
      w->depth.push_back(f.depth);
    }
    return Status::Ok();
  };
}

void BackboneSource::Release(int before, const std::function<bool(int)>& keep) {
  for (auto it = held_.begin(); it != held_.end() && it->first < before;)
    it = keep(it->first) ? std::next(it) : held_.erase(it);
}

}  // namespace sure::app
