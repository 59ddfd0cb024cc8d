#include "apps/suremap/source_backbone.h"

#include <algorithm>
#include <chrono>
#include <filesystem>

#include "apps/suremap/cli_util.h"
#include "apps/suremap/consistency_uncertainty.h"
#include "apps/suremap/outputs.h"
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

Status ListFolder(const std::string& src, std::vector<std::string>* files) {
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(src, ec)) {
    if (!e.is_regular_file()) continue;
    std::string ext = e.path().extension().string();
    std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return std::tolower(c); });
    if (ext == ".jpg" || ext == ".jpeg" || ext == ".png") files->push_back(e.path().string());
  }
  if (ec) return Status::Error("cannot list " + src + ": " + ec.message());
  std::sort(files->begin(), files->end());
  if (files->empty()) return Status::Error("no .jpg/.jpeg/.png images in " + src);
  return Status::Ok();
}

}  // namespace

Status ListImages(const std::string& src, std::vector<std::string>* files) {
  std::error_code ec;
  files->clear();
  if (fs::is_directory(src, ec)) return ListFolder(src, files);
  if (!fs::is_regular_file(src, ec))
    return Status::Error("--images " + src + " is neither a folder nor a list file");
  std::string text;
  SURE_RETURN_IF_ERROR(FromCore(core::ReadFileToString(src, &text)));
  const fs::path base = fs::path(src).parent_path();
  size_t pos = 0;
  for (int lineno = 1; pos < text.size(); ++lineno) {
    size_t end = text.find('\n', pos);
    if (end == std::string::npos) end = text.size();
    std::string line = text.substr(pos, end - pos);
    pos = end + 1;
    while (!line.empty() && (line.back() == '\r' || line.back() == ' ')) line.pop_back();
    if (line.empty() || line[0] == '#') continue;
    fs::path p(line);
    if (p.is_relative()) p = base / p;
    if (!fs::is_regular_file(p, ec))
      return Status::Error(strformat("%s:%d: no such image %s", src.c_str(), lineno, p.string().c_str()));
    files->push_back(p.string());
  }
  if (files->empty()) return Status::Error("list " + src + " names no images");
  return Status::Ok();
}

Status BackboneSource::Open(const Model& model, const std::string& model_path, std::vector<std::string> files,
                            const PreprocessOptions& pre, const SessionOptions& so, SigmaSource sigma,
                            std::unique_ptr<BackboneSource>* out) {
  std::unique_ptr<BackboneSource> s(new BackboneSource(model, pre));
  s->model_path_ = model_path;
  s->files_ = std::move(files);
  s->so_ = so;
  s->sigma_ = sigma;
  if (s->files_.empty()) return Status::Error("no images");
  SURE_RETURN_IF_ERROR(s->pre_.load_and_process(s->files_[0], &s->first_));
  SURE_RETURN_IF_ERROR(StreamingSession::create(model, s->first_.height, s->first_.width, so, &s->session_));
  *out = std::move(s);
  return Status::Ok();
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
      .str("precision", precision_name(so_.precision))
      .integer("threads", so_.threads)
      .integer("session_bytes", session_->memory_bytes())
      .done();
}

// One image through the session (phase 1 emits its n frames at once: their time is shared); at the end,
// the frames the session still holds.
Status BackboneSource::Next(std::vector<SourceFrame>* out, bool* done) {
  std::vector<FrameOutput> outs;
  const auto b0 = Clock::now();
  if (next_ < frames()) {
    ImageU8 img;
    input_fault_ = true;
    if (next_ == 0)
      img = std::move(first_);
    else
      SURE_RETURN_IF_ERROR(pre_.load_and_process(files_[next_], &img));
    held_[next_] = img;
    input_fault_ = false;
    SURE_RETURN_IF_ERROR(session_->push(img, &outs));
    ++next_;
  } else {
    input_fault_ = false;
    SURE_RETURN_IF_ERROR(session_->finish(&outs));
    *done = true;
  }
  const double ms = std::chrono::duration<double, std::milli>(Clock::now() - b0).count();
  for (FrameOutput& fo : outs) out->push_back(Convert(fo, ms / static_cast<double>(outs.size())));
  return Status::Ok();
}

SourceFrame BackboneSource::Convert(FrameOutput& fo, double ms) {
  SourceFrame sf;
  sf.index = fo.index;
  sf.source_ms = ms;
  StreamFrame& f = sf.frame;
  f.world_T_cam = ToIsometry(fo.c2w);
  f.K = ToPinhole(fo.K);
  f.w = session_->width();
  f.h = session_->height();
  f.depth = std::move(fo.depth);
  const size_t hw = f.depth.size();
  if (sigma_ == SigmaSource::head && fo.sigma_logvar.size() == 2 * hw) {
    f.log_var_u.assign(fo.sigma_logvar.begin(), fo.sigma_logvar.begin() + hw);
    f.log_var_v.assign(fo.sigma_logvar.begin() + hw, fo.sigma_logvar.end());
  } else if (sigma_ == SigmaSource::consistency) {
    ConsistencyLogVariance(f.depth, f.K, prev_depth_, prev_K_, f.w, f.h, prev_pose_.inverse() * f.world_T_cam,
                           &f.log_var_u);
    f.log_var_v = f.log_var_u;
  }
  f.rgb = held_.at(fo.index).rgb;
  f.descriptor = std::move(fo.descriptor);
  prev_depth_ = f.depth;
  prev_K_ = f.K;
  prev_pose_ = f.world_T_cam;
  return sf;
}

WindowTask BackboneSource::PrepareWindow(const WindowRequest& r) {
  std::vector<ImageU8> frames;
  std::vector<int> ids;
  if (r.is_loop()) {  // loop windows re-read their (old) frames from disk
    for (int id : r.frames) {
      ImageU8 im;
      if (pre_.load_and_process(files_[id], &im).ok()) frames.push_back(std::move(im)), ids.push_back(id);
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
