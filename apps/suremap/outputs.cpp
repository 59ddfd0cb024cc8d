#include "apps/suremap/outputs.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>

#include "apps/suremap/file_formats.h"
#include "runtime/json.h"
#include "surecore/camera.h"

namespace sure::app {

namespace fs = std::filesystem;

Status OutputDir::Open(const std::string& dir, bool overwrite) {
  std::error_code ec;
  if (fs::exists(dir, ec)) {
    if (!fs::is_directory(dir, ec)) return Status::Error(dir + " exists and is not a folder");
    if (!overwrite && !fs::is_empty(dir, ec))
      return Status::Error("output folder " + dir + " is not empty (pass --overwrite to replace its files)");
  } else if (!fs::create_directories(dir, ec) || ec) {
    return Status::Error("cannot create output folder " + dir + (ec ? ": " + ec.message() : ""));
  }
  dir_ = dir;
  return Status::Ok();
}

Status OutputDir::Write(const std::string& rel, const std::string& bytes) const {
  const fs::path path = fs::path(dir_) / rel;
  std::error_code ec;
  fs::create_directories(path.parent_path(), ec);
  const std::string tmp = path.string() + ".tmp";
  {
    std::ofstream f(tmp, std::ios::binary | std::ios::trunc);
    if (!f) return Status::Error("cannot write " + tmp);
    f.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
    f.flush();
    if (!f) {
      f.close();
      fs::remove(tmp, ec);
      return Status::Error("write failed: " + tmp);
    }
  }
  fs::rename(tmp, path, ec);
  if (ec) {
    fs::remove(tmp, ec);
    return Status::Error("cannot rename " + tmp + " to " + path.string());
  }
  return Status::Ok();
}

Status WriteTrajectories(const OutputDir& out, const Pipeline& p, const std::vector<double>& stamps) {
  const auto full = p.Trajectory(Stage::full), raw = p.Trajectory(Stage::raw);
  SURE_RETURN_IF_ERROR(out.Write("trajectory_raw.tum", EncodeTum(stamps, raw)));
  SURE_RETURN_IF_ERROR(out.Write("trajectory.kitti", EncodeKitti(full)));
  return out.Write("trajectory.tum", EncodeTum(stamps, full));
}

Status WritePointCloud(const OutputDir& out, const Pipeline& p) {
  std::vector<Eigen::Vector3f> pts;
  std::vector<std::array<uint8_t, 3>> rgb;
  p.Map(&pts, &rgb);
  return out.Write("points.ply", EncodePly(pts, rgb));
}

Status WriteDepthPng(const OutputDir& out, int frame, int w, int h, const std::vector<float>& depth) {
  std::vector<uint16_t> mm(depth.size(), 0);
  for (size_t i = 0; i < depth.size(); ++i)
    if (std::isfinite(depth[i]) && depth[i] > 0)
      mm[i] = static_cast<uint16_t>(std::min(65535.0, std::round(depth[i] * 1000.0)));
  char name[64];
  std::snprintf(name, sizeof name, "depth/%06d.png", frame);
  return out.Write(name, EncodePng16(w, h, mm));
}

Status WriteUncertaintyPng(const OutputDir& out, int frame, int w, int h, const std::vector<float>& su,
                           const std::vector<float>& sv) {
  static const float kRamp[5][3] = {{0, 0, 255}, {0, 255, 255}, {0, 255, 0}, {255, 255, 0}, {255, 0, 0}};
  const double lo = std::log(0.5), hi = std::log(20.0);
  std::vector<uint8_t> rgb(static_cast<size_t>(w) * h * 3, 0);
  for (size_t i = 0; i < su.size() && i < sv.size(); ++i) {
    const float s = core::SigmaGeo(su[i], sv[i]);
    if (!std::isfinite(s)) continue;
    const double a = std::clamp((std::log(std::max(s, 1e-6f)) - lo) / (hi - lo), 0.0, 1.0) * 4.0;
    const int k = std::min(3, static_cast<int>(a));
    const double f = a - k;
    for (int c = 0; c < 3; ++c)
      rgb[3 * i + c] = static_cast<uint8_t>((1 - f) * kRamp[k][c] + f * kRamp[k + 1][c]);
  }
  char name[64];
  std::snprintf(name, sizeof name, "uncertainty/%06d.png", frame);
  return out.Write(name, EncodePngRgb(w, h, rgb));
}

std::string JsonNumber(double v) {
  if (!std::isfinite(v)) return "null";
  char b[40];
  std::snprintf(b, sizeof b, "%.9g", v);
  return b;
}

void Json::key(const std::string& k) {
  if (!body_.empty()) body_ += ",";
  body_ += json_quote(k) + ":";
}
Json& Json::num(const std::string& k, double v) {
  key(k);
  body_ += JsonNumber(v);
  return *this;
}
Json& Json::integer(const std::string& k, long long v) {
  key(k);
  body_ += std::to_string(v);
  return *this;
}
Json& Json::str(const std::string& k, const std::string& v) {
  key(k);
  body_ += json_quote(v);
  return *this;
}
Json& Json::boolean(const std::string& k, bool v) {
  key(k);
  body_ += v ? "true" : "false";
  return *this;
}
Json& Json::raw(const std::string& k, const std::string& v) {
  key(k);
  body_ += v;
  return *this;
}

std::string JsonArray(const std::vector<std::string>& items) {
  std::string s = "[";
  for (size_t i = 0; i < items.size(); ++i) s += (i ? "," : "") + items[i];
  return s + "]";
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
      .raw("windows", JsonArray(windows))
      .done();
}

long long PeakRssBytes() {
  std::ifstream f("/proc/self/status");
  std::string line;
  while (std::getline(f, line))
    if (line.rfind("VmHWM:", 0) == 0) return std::atoll(line.c_str() + 6) * 1024;
  return 0;
}

}  // namespace sure::app
