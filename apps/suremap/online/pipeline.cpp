#include "apps/suremap/online/pipeline.h"

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstring>

#include "apps/suremap/common/json_builder.h"

namespace sure::app {

Pipeline::Pipeline(const PipelineOptions& opt) : opt_(opt), corrector_(opt.cfg) {
  if (opt.spill_chain) corrector_.SpillSettled(opt.spill_dir);
}

const core::FrameReport& Pipeline::Push(const StreamFrame& f) {
  core::FrameInput in;
  in.world_T_cam = f.world_T_cam;
  in.K = f.K;
  in.depth = {f.depth.data(), f.w, f.h, f.w};
  const bool sigma = f.log_var_u.size() == f.depth.size() && f.log_var_v.size() == f.depth.size();
  if (sigma) in.sigma = {f.log_var_u.data(), f.log_var_v.data(), f.w};
  std::vector<uint8_t> gray;  // loop verification features (a frame with a descriptor may be a loop end)
  if (!f.descriptor.empty()) {
    in.descriptor =
        Eigen::Map<const Eigen::VectorXf>(f.descriptor.data(), static_cast<long>(f.descriptor.size()));
    if (opt_.cfg.loop.enabled && f.rgb.size() == 3 * f.depth.size()) {
      int gw = 0, gh = 0;
      gray = core::GrayFromRgb(f.rgb.data(), f.w, f.h, 1, &gw, &gh);
      in.gray = {gray.data(), gw, gh, gw};
    }
  }
  last_ = corrector_.AddFrame(in);
  ++frames_;
  gn_edges_run_ += last_.gn_run ? 1 : 0;
  gn_edges_accepted_ += last_.gn_run && last_.gn.accepted() ? 1 : 0;
  keyframes_ += (last_.keyframe.fixed ? 1 : 0) + (last_.keyframe.midpoint >= 0 ? 1 : 0);

  std::vector<Eigen::Vector3f> cam;
  std::vector<int> pixels;
  if (opt_.build_map && !f.depth.empty())
    core::FilterPoints(in.depth, in.sigma, f.K, opt_.cfg.filter, &filter_ws_, &cam, &pixels);
  Spill(cam, pixels, f);
  return last_;
}

namespace {
constexpr size_t kPointBytes = 3 * sizeof(float) + 3;  // one spilled point: x y z, r g b
using SpillCount = int32_t;                            // a frame's record: its point count, its points

std::FILE* OpenSpill(const std::string& dir) {
#ifdef O_TMPFILE
  if (!dir.empty()) {
    const int fd = open(dir.c_str(), O_TMPFILE | O_RDWR | O_CLOEXEC, 0600);
    if (fd >= 0) {
      if (std::FILE* f = fdopen(fd, "w+b")) return f;
      close(fd);
    }
  }
#endif
  return std::tmpfile();
}
}  // namespace

// Appends one frame's record to the spill file (opened at the first frame).
void Pipeline::Spill(const std::vector<Eigen::Vector3f>& cam, const std::vector<int>& pixels,
                     const StreamFrame& f) {
  if (!opt_.build_map || spill_failed_) return;
  if (!spill_) spill_.reset(OpenSpill(opt_.spill_dir));
  const bool colour = f.rgb.size() == 3 * f.depth.size() && pixels.size() == cam.size();
  const SpillCount n = static_cast<SpillCount>(cam.size());
  spill_buf_.resize(sizeof n + cam.size() * kPointBytes);
  std::memcpy(spill_buf_.data(), &n, sizeof n);
  uint8_t* b = spill_buf_.data() + sizeof n;
  for (size_t k = 0; k < cam.size(); ++k, b += kPointBytes) {
    std::memcpy(b, cam[k].data(), 3 * sizeof(float));
    for (int c = 0; c < 3; ++c) b[12 + c] = colour ? f.rgb[3 * static_cast<size_t>(pixels[k]) + c] : 200;
  }
  if (!spill_ || std::fwrite(spill_buf_.data(), 1, spill_buf_.size(), spill_.get()) != spill_buf_.size()) {
    spill_failed_ = true;  // reported by ForEachMapPoint
    return;
  }
  map_points_ += n;
}

void Pipeline::AddWindow(const WindowPrediction& w, int arrived_at) {
  core::WindowInput in;
  in.frame_ids = w.frames;
  in.world_T_cam = w.world_T_cam;
  for (const auto& d : w.depth) in.depth.push_back({d.data(), w.w, w.h, w.w});
  for (const auto& d : w.stream_depth) in.stream_depth.push_back({d.data(), w.w, w.h, w.w});
  WindowRecord rec;
  rec.name = w.name;
  rec.first = w.frames.empty() ? 0 : w.frames.front();
  rec.last = w.frames.empty() ? 0 : w.frames.back();
  rec.arrived_at = arrived_at;
  rec.report = corrector_.AddWindow(in);
  windows_.push_back(rec);
  ++windows_applied_;
  if (windows_.size() > kMaxWindowRecords) windows_.pop_front();
}

std::string LoopListJson(const Pipeline& p, const FrameStamps& stamps) {
  std::vector<std::string> items;
  auto stamp = [&](int k) { return k >= 0 ? stamps[k] : k; };
  for (const core::LoopRecord& l : p.loops())
    items.push_back(Json()
                        .num("i", stamp(l.i))
                        .num("j", stamp(l.j))
                        .num("similarity", l.similarity)
                        .boolean("accepted", l.accepted)
                        .str("reason", l.reason)
                        .integer("inliers", l.inliers)
                        .num("rmse", l.rmse)
                        .done());
  return JsonArray(items);
}

std::string PipelineJson(const Pipeline& p) {
  std::vector<std::string> windows;
  for (const WindowRecord& w : p.windows()) {
    const core::WindowReport& r = w.report;
    windows.push_back(Json()
                          .str("name", w.name)
                          .integer("first", w.first)
                          .integer("last", w.last)
                          .integer("applied_after_frame", w.arrived_at)
                          .boolean("accepted", r.accepted)
                          .str("reason", r.reason ? r.reason : "")
                          .integer("pairs", r.pairs)
                          .num("eta", r.eta.scale)
                          .num("phi", r.cue.phi)
                          .num("spread", r.cue.spread)
                          .integer("observations", r.cue.observations)
                          .num("anchor_frame", r.accepted ? r.anchor.frame : NAN)
                          .num("applied_scale", r.accepted ? std::exp(r.anchor.log_scale) : NAN)
                          .done());
  }
  return Json()
      .integer("frames", p.frames())
      .integer("keyframes", p.keyframes())
      .integer("gn_edges_run", p.gn_edges_run())
      .integer("gn_edges_accepted", p.gn_edges_accepted())
      .integer("scale_anchors", p.scale_anchors())
      .integer("map_points", p.map_points())
      .integer("loop_keyframes_kept", p.corrector().loop_keyframes_kept())
      .integer("loop_keyframes_forgotten", p.corrector().loop_keyframes_forgotten())
      .raw("windows", JsonArray(windows))
      .done();
}

bool Pipeline::ForEachMapPoint(const MapVisitor& visit, std::string* error) const {
  if (spill_failed_) return (*error = "cannot write the map's spill file (disk full?)"), false;
  if (!spill_) return true;
  if (std::fflush(spill_.get()) != 0)
    return (*error = "cannot write the map's spill file (disk full?)"), false;
  if (std::fseek(spill_.get(), 0, SEEK_SET) != 0)
    return (*error = "cannot read the map's spill file back"), false;
  std::vector<uint8_t> buf;
  bool short_read = false;
  ForEachPose(core::Stage::full, 0, [&](int, const Eigen::Isometry3d& pose) {
    SpillCount n = 0;
    if (short_read || std::fread(&n, sizeof n, 1, spill_.get()) != 1) return (void)(short_read = true);
    buf.resize(static_cast<size_t>(n) * kPointBytes);
    if (n > 0 && std::fread(buf.data(), 1, buf.size(), spill_.get()) != buf.size())
      return (void)(short_read = true);
    const Eigen::Isometry3f T = pose.cast<float>();
    for (SpillCount k = 0; k < n; ++k) {
      Eigen::Vector3f q;
      std::memcpy(q.data(), buf.data() + k * kPointBytes, 3 * sizeof(float));
      const uint8_t* c = buf.data() + k * kPointBytes + 12;
      visit(T * q, {c[0], c[1], c[2]});
    }
  });
  std::fseek(spill_.get(), 0, SEEK_END);  // further frames append
  if (short_read) return (*error = "the map's spill file is short"), false;
  return true;
}

}  // namespace sure::app
