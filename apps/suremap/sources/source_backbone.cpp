#include "apps/suremap/sources/source_backbone.h"

#include <chrono>

#include "apps/suremap/common/cli_util.h"
#include "apps/suremap/common/json_builder.h"
#include "runtime/stream/c2w.h"
#include "surecore/io/atomic_file.h"

namespace sure::app {
namespace {

using Clock = std::chrono::steady_clock;

core::Pinhole ToPinhole(const std::array<float, 9>& K) {
  return {K[0], K[4], K[2], K[5]};
}

}  // namespace

std::string BackboneSource::RestartsJson() const {
  std::vector<std::string> items;
  for (const StreamRestart& r : stream_->restarts()) {
    std::vector<std::string> overlap;
    for (int p : r.overlap) overlap.push_back(std::to_string(numbers_.Number(p)));
    items.push_back(Json()
                        .integer("at_frame", numbers_.Number(r.at))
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
  s->so_.resident =
      s->reader_->frames() <= 0;  // a live stream fills its sessions: their memory from the start
  bool end = false;
  SURE_RETURN_IF_ERROR(s->ReadFrame(&s->first_, &end));
  if (end) return Status::Error(s->reader_->input() + ": no frames in the input");
  SURE_RETURN_IF_ERROR(WindowedStream::create(model, s->first_.height, s->first_.width, s->so_, &s->stream_));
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
  numbers_.Add(number);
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
      .integer("kv_kept_frames", stream_->kept_frames())
      .str("precision", precision_name(so_.precision))
      .integer("threads", so_.threads)
      .integer("session_bytes", stream_->memory_bytes())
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
    if (Status st = stream_->push(img, &outs, kf); !st.ok()) {
      input_fault_ = stream_->model_fault();  // a corrupt model file is bad input
      return st;
    }
    ++next_;
  } else {
    if (Status st = stream_->finish(&outs); !st.ok()) {
      input_fault_ = stream_->model_fault();
      return st;
    }
    *done = true;
  }
  const double ms = std::chrono::duration<double, std::milli>(Clock::now() - b0).count();
  for (FrameOutput& fo : outs) out->push_back(Convert(fo, ms / static_cast<double>(outs.size())));
  return Status::Ok();
}

SourceFrame BackboneSource::Convert(FrameOutput& fo, double ms) {
  const int pos = fo.index;  // stream position
  SourceFrame sf;
  sf.index = numbers_.Number(pos);
  sf.source_ms = ms;
  StreamFrame& f = sf.frame;
  f.world_T_cam = c2w_isometry(fo.world_c2w);
  f.K = ToPinhole(fo.K);
  f.w = stream_->width();
  f.h = stream_->height();
  f.depth = std::move(fo.depth);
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
  return sf;
}

WindowTask BackboneSource::PrepareWindow(const WindowRequest& r) {
  std::vector<ImageU8> frames;
  std::vector<int> ids;
  if (r.is_loop()) {  // loop windows re-read their (old) frames from disk
    for (int id : r.frames) {
      ImageU8 raw, im;
      if (reader_->Reread(numbers_.Number(id), &raw) && pre_.process(raw, "", &im).ok())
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
      w->world_T_cam.push_back(c2w_isometry(f.c2w));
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
