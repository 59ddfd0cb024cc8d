#include "apps/suremap/sources/predictions_io.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <sstream>

#include "apps/suremap/common/cli_util.h"
#include "runtime/format/json.h"
#include "runtime/image/image.h"
#include "surecore/io/atomic_file.h"
#include "surecore/io/image_io.h"
#include "surecore/io/trajectory_io.h"

namespace sure::app {

namespace fs = std::filesystem;

namespace {

// A greyscale PFM (rows top to bottom); a colour "PF" file is an error.
Status ReadGreyPfm(const std::string& path, int* w, int* h, std::vector<float>* data) {
  core::ImageF img;
  SURE_RETURN_IF_ERROR(core::ReadPfm(path, &img));
  if (img.channels != 1) return Status::Error(path + ": not a greyscale PFM (magic 'Pf')");
  *w = img.w;
  *h = img.h;
  *data = std::move(img.data);
  return Status::Ok();
}

Status ReadTumPoses(const std::string& path, std::vector<double>* stamps,
                    std::vector<Eigen::Isometry3d>* poses) {
  core::Trajectory t;
  SURE_RETURN_IF_ERROR(core::ReadTumTrajectory(path, &t));
  *stamps = std::move(t.stamps);
  *poses = std::move(t.poses);
  return Status::Ok();
}

std::string Indexed(const std::string& dir, int index, const char* suffix) {
  char name[64];
  std::snprintf(name, sizeof name, "%06d%s", index, suffix);
  return (fs::path(dir) / name).string();
}

// The one existing dir/%06d.ext among the given extensions ("" when none); two of them are ambiguous.
Status FindIndexed(const std::string& dir, int index, std::initializer_list<const char*> exts,
                   std::string* out) {
  std::error_code ec;
  out->clear();
  for (const char* e : exts) {
    const std::string p = Indexed(dir, index, e);
    if (!fs::is_regular_file(p, ec)) continue;
    if (!out->empty()) return Status::Error("both " + *out + " and " + p + " exist: which one is meant?");
    *out = p;
  }
  return Status::Ok();
}

// Intrinsics whose rays and points stay finite in float: fx, fy in [0.01, 1e7] px, |cx|, |cy| <= 1e6 px.
bool SanePinhole(double fx, double fy, double cx, double cy) {
  const auto focal = [](double f) { return f >= 0.01 && f <= 1e7; };
  return focal(fx) && focal(fy) && std::abs(cx) <= 1e6 && std::abs(cy) <= 1e6;
}

Status ReadMeta(const std::string& path, PredictionsMeta* m) {
  std::string text;
  if (!fs::is_regular_file(path)) return Status::Error("missing " + path);
  SURE_RETURN_IF_ERROR(core::ReadFileToString(path, &text, core::kMaxTextBytes));
  JsonValue v;
  if (Status st = json_parse(text, &v); !st.ok())
    return Status::Error(path + ": invalid JSON: " + st.message());
  if (!v.is_object()) return Status::Error(path + ": expected a JSON object");
  auto number = [&](const char* key, bool required, double* out) -> Status {
    const JsonValue* x = v.find(key);
    if (!x) return required ? Status::Error(path + ": missing \"" + key + "\"") : Status::Ok();
    if (!x->is_number() || !std::isfinite(x->as_double()))
      return Status::Error(path + ": \"" + key + "\" must be a number");
    *out = x->as_double();
    return Status::Ok();
  };
  double w = 0, h = 0;
  SURE_RETURN_IF_ERROR(number("width", true, &w));
  SURE_RETURN_IF_ERROR(number("height", true, &h));
  SURE_RETURN_IF_ERROR(number("fx", true, &m->fx));
  SURE_RETURN_IF_ERROR(number("fy", true, &m->fy));
  SURE_RETURN_IF_ERROR(number("cx", true, &m->cx));
  SURE_RETURN_IF_ERROR(number("cy", true, &m->cy));
  SURE_RETURN_IF_ERROR(number("depth_scale", false, &m->depth_scale));
  if (w < 1 || h < 1 || w > 16384 || h > 16384 || w != std::floor(w) || h != std::floor(h))
    return Status::Error(path + ": width and height must be positive integers");
  if (!SanePinhole(m->fx, m->fy, m->cx, m->cy))
    return Status::Error(path + ": fx and fy must be in [0.01, 1e7] px, |cx| and |cy| at most 1e6 px");
  if (m->depth_scale <= 0) return Status::Error(path + ": depth_scale must be positive");
  m->width = static_cast<int>(w);
  m->height = static_cast<int>(h);
  return Status::Ok();
}

// Frame indices from TUM stamps: non-negative integers, strictly ascending.
Status StampsToFrames(const std::string& path, const std::vector<double>& stamps, std::vector<int>* frames) {
  frames->clear();
  for (size_t i = 0; i < stamps.size(); ++i) {
    const double s = stamps[i];
    if (s < 0 || std::abs(s - std::round(s)) > 1e-6 || s > 1e8)
      return Status::Error(
          strformat("%s: timestamp %.6f of pose %zu is not a frame index", path.c_str(), s, i + 1));
    const int f = static_cast<int>(std::round(s));
    if (!frames->empty() && f <= frames->back())
      return Status::Error(strformat("%s: frame indices must be strictly ascending (%d after %d)",
                                     path.c_str(), f, frames->back()));
    frames->push_back(f);
  }
  return Status::Ok();
}

Status CheckSize(const std::string& path, int w, int h, const PredictionsMeta& m) {
  if (w != m.width || h != m.height)
    return Status::Error(
        strformat("%s is %dx%d, but meta.json says %dx%d", path.c_str(), w, h, m.width, m.height));
  return Status::Ok();
}

Status LoadSigma(const std::string& path, const PredictionsMeta& m, std::vector<float>* s) {
  int w = 0, h = 0;
  SURE_RETURN_IF_ERROR(ReadGreyPfm(path, &w, &h, s));
  SURE_RETURN_IF_ERROR(CheckSize(path, w, h, m));
  // Non-finite log-variances: the map's median of the finite values (the official runner's rule).
  std::vector<float> finite;
  for (float x : *s)
    if (std::isfinite(x)) finite.push_back(x);
  if (finite.size() == s->size()) return Status::Ok();
  float med = 0.0f;
  if (!finite.empty()) {
    std::nth_element(finite.begin(), finite.begin() + finite.size() / 2, finite.end());
    med = finite[finite.size() / 2];
  }
  for (float& x : *s)
    if (!std::isfinite(x)) x = med;
  return Status::Ok();
}

// intrinsics.txt: one "index fx fy cx cy" line for each frame of `frames` ('#' comments, blank lines).
Status ReadIntrinsics(const std::string& intr, const std::vector<int>& frames,
                      std::map<int, core::Pinhole>* out) {
  std::string text;
  SURE_RETURN_IF_ERROR(core::ReadFileToString(intr, &text, core::kMaxTextBytes));
  std::istringstream in(text);
  std::string line;
  for (int lineno = 1; std::getline(in, line); ++lineno) {
    if (line.find_first_not_of(" \t\r") == std::string::npos || line[line.find_first_not_of(" \t\r")] == '#')
      continue;
    std::istringstream ls(line);
    double idx, fx, fy, cx, cy;
    std::string rest;
    if (!(ls >> idx >> fx >> fy >> cx >> cy) || (ls >> rest) || idx < 0 || idx > 1e8 ||
        idx != std::floor(idx) || !SanePinhole(fx, fy, cx, cy))
      return Status::Error(
          strformat("%s:%d: expected \"index fx fy cx cy\" with fx, fy in [0.01, 1e7] px, "
                    "|cx|, |cy| <= 1e6 px",
                    intr.c_str(), lineno));
    const int f = static_cast<int>(idx);
    if (!std::binary_search(frames.begin(), frames.end(), f))
      return Status::Error(strformat("%s:%d: frame %d is not in poses.tum", intr.c_str(), lineno, f));
    if (!out->emplace(f, core::Pinhole{fx, fy, cx, cy}).second)
      return Status::Error(strformat("%s:%d: a second line for frame %d", intr.c_str(), lineno, f));
  }
  for (int f : frames)
    if (!out->count(f))
      return Status::Error(strformat(
          "%s: no line for frame %d (it gives every frame of poses.tum or is absent)", intr.c_str(), f));
  return Status::Ok();
}

// windows/<name>/{poses.tum, depth/}: every window's frames (frames of poses.tum) and depth files, sorted by
// last frame.
Status ListWindows(const std::string& win_dir, const std::vector<int>& frames, std::vector<WindowSpec>* out) {
  std::error_code ec;
  std::vector<fs::path> names;
  for (const auto& e : fs::directory_iterator(win_dir, ec))
    if (e.is_directory()) names.push_back(e.path());
  std::sort(names.begin(), names.end());
  for (const fs::path& wd : names) {
    WindowSpec w;
    w.name = wd.filename().string();
    w.dir = wd.string();
    const std::string wp = (wd / "poses.tum").string();
    if (!fs::is_regular_file(wp, ec)) return Status::Error("missing " + wp);
    std::vector<double> ws;
    SURE_RETURN_IF_ERROR(ReadTumPoses(wp, &ws, &w.world_T_cam));
    SURE_RETURN_IF_ERROR(StampsToFrames(wp, ws, &w.frames));
    if (w.frames.size() < 2) return Status::Error(wp + ": a window needs at least 2 frames");
    for (int f : w.frames) {
      if (!std::binary_search(frames.begin(), frames.end(), f))
        return Status::Error(strformat("%s: frame %d is not in poses.tum", wp.c_str(), f));
      std::string d;
      SURE_RETURN_IF_ERROR(FindIndexed((wd / "depth").string(), f, {".png", ".pfm"}, &d));
      if (d.empty())
        return Status::Error(strformat("missing window depth for frame %d in %s/depth", f, w.dir.c_str()));
      w.depth_files.push_back(d);
    }
    out->push_back(std::move(w));
  }
  std::stable_sort(out->begin(), out->end(), [](const WindowSpec& a, const WindowSpec& b) {
    return a.frames.back() < b.frames.back();
  });
  return Status::Ok();
}

}  // namespace

core::Pinhole PredictionsDir::K(int frame) const {
  auto it = intrinsics.find(frame);
  if (it != intrinsics.end()) return it->second;
  return {meta.fx, meta.fy, meta.cx, meta.cy};
}

Status OpenPredictions(const std::string& dir, PredictionsDir* out) {
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) return Status::Error("predictions folder " + dir + " does not exist");
  PredictionsDir p;
  p.dir = dir;
  SURE_RETURN_IF_ERROR(ReadMeta((fs::path(dir) / "meta.json").string(), &p.meta));
  const std::string poses = (fs::path(dir) / "poses.tum").string();
  if (!fs::is_regular_file(poses, ec)) return Status::Error("missing " + poses);
  std::vector<double> stamps;
  SURE_RETURN_IF_ERROR(ReadTumPoses(poses, &stamps, &p.world_T_cam));
  SURE_RETURN_IF_ERROR(StampsToFrames(poses, stamps, &p.frames));

  const std::string depth_dir = (fs::path(dir) / "depth").string();
  if (!fs::is_directory(depth_dir, ec)) return Status::Error("missing folder " + depth_dir);
  for (int f : p.frames) {
    std::string d;
    SURE_RETURN_IF_ERROR(FindIndexed(depth_dir, f, {".png", ".pfm"}, &d));
    if (d.empty())
      return Status::Error(
          strformat("missing depth for frame %d: %s (or .pfm)", f, Indexed(depth_dir, f, ".png").c_str()));
    p.depth_files.push_back(d);
  }
  const std::string img_dir = (fs::path(dir) / "images").string();
  if (fs::is_directory(img_dir, ec)) {
    for (int f : p.frames) {
      std::string im;
      SURE_RETURN_IF_ERROR(FindIndexed(img_dir, f, {".jpg", ".png", ".jpeg"}, &im));
      if (im.empty())
        return Status::Error(
            strformat("%s exists but holds no image for frame %d (%06d.jpg|png)", img_dir.c_str(), f, f));
      p.image_files.push_back(im);
    }
  }
  const std::string sig_dir = (fs::path(dir) / "sigma").string();
  if (fs::is_directory(sig_dir, ec)) {
    for (int f : p.frames) {
      const std::string u = Indexed(sig_dir, f, "_u.pfm"), v = Indexed(sig_dir, f, "_v.pfm");
      if (!fs::is_regular_file(u, ec) || !fs::is_regular_file(v, ec))
        return Status::Error(
            strformat("%s exists but lacks %06d_u.pfm / %06d_v.pfm for frame %d", sig_dir.c_str(), f, f, f));
      p.sigma_u_files.push_back(u);
      p.sigma_v_files.push_back(v);
    }
  }
  const std::string desc_dir = (fs::path(dir) / "descriptors").string();
  if (fs::is_directory(desc_dir, ec))
    for (int f : p.frames) {
      const std::string d = Indexed(desc_dir, f, ".bin");
      if (!fs::is_regular_file(d, ec)) return Status::Error("missing descriptor " + d);
      p.descriptor_files.push_back(d);
    }

  const std::string intr = (fs::path(dir) / "intrinsics.txt").string();
  if (fs::exists(fs::symlink_status(intr, ec)))  // a FIFO or a folder is refused by the reader, not skipped
    SURE_RETURN_IF_ERROR(ReadIntrinsics(intr, p.frames, &p.intrinsics));
  const std::string win_dir = (fs::path(dir) / "windows").string();
  if (fs::is_directory(win_dir, ec)) SURE_RETURN_IF_ERROR(ListWindows(win_dir, p.frames, &p.windows));
  *out = std::move(p);
  return Status::Ok();
}

Status LoadDepth(const std::string& path, const PredictionsMeta& m, std::vector<float>* depth) {
  int w = 0, h = 0;
  const bool pfm = path.size() > 4 && path.compare(path.size() - 4, 4, ".pfm") == 0;
  if (pfm) {
    SURE_RETURN_IF_ERROR(ReadGreyPfm(path, &w, &h, depth));
    SURE_RETURN_IF_ERROR(CheckSize(path, w, h, m));
    for (size_t i = 0; i < depth->size(); ++i) {
      float& d = (*depth)[i];
      if (!std::isfinite(d))
        return Status::Error(
            strformat("%s: non-finite depth at pixel (%zu, %zu)", path.c_str(), i % w, i / w));
      if (d < 0) d = 0;
    }
    return Status::Ok();
  }
  core::ImageInfo info;  // the size from the header first: a map bomb costs nothing
  SURE_RETURN_IF_ERROR(core::ReadImageInfo(path, &info));
  SURE_RETURN_IF_ERROR(CheckSize(path, info.w, info.h, m));
  core::Image16 png;
  SURE_RETURN_IF_ERROR(core::ReadPng16(path, &png));
  w = png.w;
  h = png.h;
  const std::vector<uint16_t>& raw = png.data;
  SURE_RETURN_IF_ERROR(CheckSize(path, w, h, m));
  depth->resize(raw.size());
  const float inv = static_cast<float>(1.0 / m.depth_scale);
  for (size_t i = 0; i < raw.size(); ++i) (*depth)[i] = raw[i] == 0 || raw[i] == 65535 ? 0.0f : raw[i] * inv;
  return Status::Ok();
}

Status LoadDescriptor(const std::string& path, std::vector<float>* d) {
  std::string bytes;
  SURE_RETURN_IF_ERROR(core::ReadFileToString(path, &bytes));
  if (bytes.empty() || bytes.size() % sizeof(float) != 0)
    return Status::Error(
        strformat("%s: %zu bytes is not a non-empty float32 vector", path.c_str(), bytes.size()));
  d->resize(bytes.size() / sizeof(float));
  std::memcpy(d->data(), bytes.data(), bytes.size());
  for (float v : *d)
    if (!std::isfinite(v)) return Status::Error(path + ": descriptor holds a non-finite value");
  return Status::Ok();
}

Status LoadFrame(const PredictionsDir& p, int k, StreamFrame* f) {
  const int index = p.frames[k];
  f->world_T_cam = p.world_T_cam[k];
  f->K = p.K(index);
  f->w = p.meta.width;
  f->h = p.meta.height;
  SURE_RETURN_IF_ERROR(LoadDepth(p.depth_files[k], p.meta, &f->depth));
  f->log_var_u.clear();
  f->log_var_v.clear();
  if (p.has_sigma()) {
    SURE_RETURN_IF_ERROR(LoadSigma(p.sigma_u_files[k], p.meta, &f->log_var_u));
    SURE_RETURN_IF_ERROR(LoadSigma(p.sigma_v_files[k], p.meta, &f->log_var_v));
  }
  f->rgb.clear();
  if (p.has_images()) {
    ImageU8 img;
    SURE_RETURN_IF_ERROR(load_image(p.image_files[k], &img));
    SURE_RETURN_IF_ERROR(CheckSize(p.image_files[k], img.width, img.height, p.meta));
    f->rgb = std::move(img.rgb);
  }
  f->descriptor.clear();
  if (p.has_descriptors()) SURE_RETURN_IF_ERROR(LoadDescriptor(p.descriptor_files[k], &f->descriptor));
  return Status::Ok();
}

Status LoadWindow(const PredictionsDir& p, const WindowSpec& w, WindowPrediction* out) {
  out->name = w.name;
  out->frames = w.frames;
  out->world_T_cam = w.world_T_cam;
  out->w = p.meta.width;
  out->h = p.meta.height;
  out->depth.assign(w.frames.size(), {});
  for (size_t k = 0; k < w.frames.size(); ++k)
    SURE_RETURN_IF_ERROR(LoadDepth(w.depth_files[k], p.meta, &out->depth[k]));
  return Status::Ok();
}

Status ValidatePredictions(const PredictionsDir& p) {
  StreamFrame f;
  for (int k = 0; k < static_cast<int>(p.frames.size()); ++k) SURE_RETURN_IF_ERROR(LoadFrame(p, k, &f));
  WindowPrediction w;
  for (const WindowSpec& s : p.windows) SURE_RETURN_IF_ERROR(LoadWindow(p, s, &w));
  return Status::Ok();
}

}  // namespace sure::app
