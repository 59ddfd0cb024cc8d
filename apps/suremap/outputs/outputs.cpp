#include "apps/suremap/outputs/outputs.h"

#include <fcntl.h>
#include <stb_image_write.h>
#include <sys/file.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <memory>

#include "apps/signals.h"
#include "apps/suremap/common/cli_util.h"
#include "runtime/format/json.h"
#include "surecore/camera.h"
#include "surecore/io/atomic_file.h"
#include "surecore/io/image_io.h"
#include "surecore/io/ply_io.h"

namespace sure::app {

namespace fs = std::filesystem;

const std::vector<std::string>& OwnedNames() {
  static const std::vector<std::string> names = {
      "trajectory.tum", "trajectory.kitti", "trajectory_raw.tum", "trajectory_gt.tum",
      "frames.jsonl",   "points.ply",       "report.json",        "report.html"};
  return names;
}

namespace {

bool EndsWith(const std::string& s, const std::string& tail) {
  return s.size() >= tail.size() && s.compare(s.size() - tail.size(), tail.size(), tail) == 0;
}

// A temporary file of an interrupted write of `name` (core::TempPath: NAME.tmp.PID).
bool IsTempOf(const std::string& file, const std::string& name) {
  return file.rfind(name + ".tmp.", 0) == 0;
}

// --overwrite: the files an earlier run of these commands left in dir (and their temp files).
void RemoveOwned(const fs::path& dir) {
  std::error_code ec;
  std::vector<fs::path> owned;
  for (const auto& e : fs::directory_iterator(dir, ec))
    for (const std::string& n : OwnedNames())
      if (e.path().filename() == n || IsTempOf(e.path().filename().string(), n)) owned.push_back(e.path());
  for (const fs::path& p : owned) fs::remove(p, ec);
  for (const char* sub : {"depth", "uncertainty"}) {
    std::vector<fs::path> maps;
    for (const auto& e : fs::directory_iterator(dir / sub, ec)) {
      const std::string name = e.path().filename().string();
      if (e.is_regular_file() && (EndsWith(name, ".png") || name.find(".png.tmp.") != std::string::npos))
        maps.push_back(e.path());
    }
    for (const fs::path& p : maps) fs::remove(p, ec);
    fs::remove(dir / sub, ec);  // only when empty
  }
}

}  // namespace

OutputDir::~OutputDir() {
  if (lock_fd_ >= 0) ::close(lock_fd_);
}

// An exclusive flock on the folder itself, held while this object lives: a second run into the same OUT is
// refused, whenever it starts (the lock goes with the process, even on SIGKILL).
Status OutputDir::Lock(const std::string& dir) {
  lock_fd_ = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (lock_fd_ < 0) return Status::Error("cannot open output folder " + dir + ": " + std::strerror(errno));
  if (::flock(lock_fd_, LOCK_EX | LOCK_NB) != 0)
    return Status::Error("output folder " + dir + " is being written by another run");
  return Status::Ok();
}

Status OutputDir::Open(const std::string& dir, bool overwrite) {
  std::error_code ec;
  if (fs::exists(dir, ec) && !fs::is_directory(dir, ec))
    return Status::Error(dir + " exists and is not a folder");
  fs::create_directories(dir, ec);
  const std::string why = ec ? ": " + ec.message() : "";
  if (!fs::is_directory(dir, ec))  // a racing run may have created it: that is no error here
    return Status::Error("cannot create output folder " + dir + why);
  if (::access(dir.c_str(), W_OK | X_OK) != 0)
    return Status::Error("output folder " + dir + " is not writable");
  SURE_RETURN_IF_ERROR(Lock(dir));
  if (!overwrite && !fs::is_empty(dir, ec))
    return Status::Error("output folder " + dir + " is not empty (pass --overwrite to replace its files)");
  if (overwrite) RemoveOwned(dir);
  dir_ = dir;
  return Status::Ok();
}

std::string OutputDir::Path(const std::string& rel) const {
  const fs::path path = fs::path(dir_) / rel;
  std::error_code ec;
  fs::create_directories(path.parent_path(), ec);
  written_.insert(rel);
  return path.string();
}

void OutputDir::RemoveWritten() const {
  std::error_code ec;
  for (const std::string& rel : written_) fs::remove(fs::path(dir_) / rel, ec);
  for (const char* sub : {"depth", "uncertainty"}) fs::remove(fs::path(dir_) / sub, ec);  // only when empty
  written_.clear();
}

Status OutputDir::Write(const std::string& rel, const std::string& bytes) const {
  return core::WriteFileAtomic(Path(rel), bytes);
}

namespace {

// 8-bit RGB PNG in memory (stb_image_write; surecore/io/image_io.h writes only 16-bit grey PNGs).
void StbAppend(void* ctx, void* data, int size) {
  static_cast<std::string*>(ctx)->append(static_cast<const char*>(data), static_cast<size_t>(size));
}

}  // namespace

std::string EncodePngRgb(int w, int h, const std::vector<uint8_t>& rgb) {
  std::string png;
  stbi_write_png_to_func(StbAppend, &png, w, h, 3, rgb.data(), 3 * w);
  return png;
}

// The apps' TUM files keep their own encoder: surecore's WriteTumTrajectory adds a "# timestamp ..." header
// line and prints 17 digits, while these files (and what reads them) have one pose per line, "%.6f" stamps.
std::string TumLine(double stamp, const Eigen::Isometry3d& world_T_cam) {
  const Eigen::Quaterniond q(world_T_cam.linear());
  const Eigen::Vector3d t = world_T_cam.translation();
  // strformat sizes the line itself: "%.9f" of a large translation is hundreds of characters.
  return strformat("%.6f %.9f %.9f %.9f %.9f %.9f %.9f %.9f\n", stamp, t.x(), t.y(), t.z(), q.x(), q.y(),
                   q.z(), q.w());
}

Status WriteTum(const OutputDir& out, const std::string& rel, const std::vector<double>& stamps,
                const std::vector<Eigen::Isometry3d>& world_T_cam) {
  std::string text;
  for (size_t i = 0; i < world_T_cam.size(); ++i)
    text += TumLine(i < stamps.size() ? stamps[i] : static_cast<double>(i), world_T_cam[i]);
  return out.Write(rel, text);
}

// Streamed into its temporary file (core::TempPath), then renamed.
Status WritePointCloud(const OutputDir& out, int64_t points, const MapReader& map) {
  const std::string path = out.Path("points.ply"), tmp = core::TempPath(path);
  std::unique_ptr<std::FILE, int (*)(std::FILE*)> f(core::CreateTemp(tmp), &std::fclose);
  if (!f) return Status::Error("cannot write " + tmp + ": " + std::strerror(errno));
  cli::register_temp(tmp);
  const std::string header = strformat(
      "ply\nformat binary_little_endian 1.0\nelement vertex %lld\nproperty float x\nproperty float y\n"
      "property float z\nproperty uchar red\nproperty uchar green\nproperty uchar blue\nend_header\n",
      static_cast<long long>(points));
  bool ok = std::fwrite(header.data(), 1, header.size(), f.get()) == header.size();
  std::string error;
  char rec[15];
  ok = map(
           [&](const Eigen::Vector3f& q, const std::array<uint8_t, 3>& c) {
             std::memcpy(rec, q.data(), 12);
             std::memcpy(rec + 12, c.data(), 3);
             ok = ok && std::fwrite(rec, 1, sizeof rec, f.get()) == sizeof rec;
           },
           &error) &&
       ok;
  ok = std::fclose(f.release()) == 0 && ok;
  if (ok && std::rename(tmp.c_str(), path.c_str()) == 0) {
    cli::unregister_temp(tmp);
    return Status::Ok();
  }
  std::remove(tmp.c_str());
  cli::unregister_temp(tmp);
  return Status::Error("cannot write " + path + (error.empty() ? "" : ": " + error));
}

Status WriteDepthPng(const OutputDir& out, int frame, int w, int h, const std::vector<float>& depth) {
  std::vector<uint16_t> mm(depth.size(), 0);
  for (size_t i = 0; i < depth.size(); ++i)
    if (std::isfinite(depth[i]) && depth[i] > 0)
      mm[i] = static_cast<uint16_t>(std::min(65535.0, std::round(depth[i] * 1000.0)));
  char name[64];
  std::snprintf(name, sizeof name, "depth/%06d.png", frame);
  if (mm.size() < static_cast<size_t>(w) * h) mm.resize(static_cast<size_t>(w) * h, 0);
  return core::WritePng16(out.Path(name), mm.data(), w, h);
}

std::vector<uint8_t> UncertaintyRgb(int w, int h, const std::vector<float>& su,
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
  return rgb;
}

Status WriteUncertaintyPng(const OutputDir& out, int frame, int w, int h, const std::vector<float>& su,
                           const std::vector<float>& sv) {
  const std::vector<uint8_t> rgb = UncertaintyRgb(w, h, su, sv);
  char name[64];
  std::snprintf(name, sizeof name, "uncertainty/%06d.png", frame);
  return out.Write(name, EncodePngRgb(w, h, rgb));
}

long long PeakRssBytes() {
  std::ifstream f("/proc/self/status");
  std::string line;
  while (std::getline(f, line))
    if (line.rfind("VmHWM:", 0) == 0) return std::atoll(line.c_str() + 6) * 1024;
  return 0;
}

}  // namespace sure::app
