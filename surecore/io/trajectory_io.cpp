#include "surecore/io/trajectory_io.h"

#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <sstream>

#include "surecore/io/atomic_file.h"

namespace sure::core {
namespace {

// Splits a line into numbers (separators: spaces, tabs, commas). Returns false on a token that is not a
// number.
bool parse_numbers(const std::string& line, std::vector<double>* values, std::string* bad_token) {
  values->clear();
  size_t i = 0;
  while (i < line.size()) {
    while (i < line.size() && (line[i] == ' ' || line[i] == '\t' || line[i] == ',' || line[i] == '\r')) ++i;
    if (i >= line.size()) break;
    size_t j = i;
    while (j < line.size() && !(line[j] == ' ' || line[j] == '\t' || line[j] == ',' || line[j] == '\r')) ++j;
    const std::string tok = line.substr(i, j - i);
    char* end = nullptr;
    errno = 0;
    const double v = std::strtod(tok.c_str(), &end);
    if (end != tok.c_str() + tok.size() || (errno == ERANGE && !std::isfinite(v))) {  // a denormal is finite
      *bad_token = tok;
      return false;
    }
    values->push_back(v);
    i = j;
  }
  return true;
}

// Calls fn(line_number, numbers) for every non-empty, non-comment line.
template <class Fn>
Status for_each_row(const std::string& path, size_t expected, const char* layout, Fn fn) {
  std::string bytes;
  SURE_CORE_RETURN_IF_ERROR(ReadFileToString(path, &bytes, kMaxTextBytes));
  std::istringstream in(bytes);
  std::string line, bad;
  std::vector<double> v;
  int line_no = 0;
  while (std::getline(in, line)) {
    ++line_no;
    const size_t first = line.find_first_not_of(" \t\r");
    if (first == std::string::npos || line[first] == '#') continue;
    if (!parse_numbers(line, &v, &bad))
      return Status::Error(strformat("%s:%d: '%s' is not a number", path.c_str(), line_no, bad.c_str()));
    if (v.size() != expected)
      return Status::Error(strformat("%s:%d: expected %zu numbers (%s), got %zu", path.c_str(), line_no,
                                     expected, layout, v.size()));
    for (double x : v)
      if (!std::isfinite(x))
        return Status::Error(strformat("%s:%d: non-finite value (NaN or inf)", path.c_str(), line_no));
    SURE_CORE_RETURN_IF_ERROR(fn(line_no, v));
  }
  return Status::Ok();
}

Status CheckTranslation(const std::string& path, int line_no, const Eigen::Vector3d& t) {
  if (t.lpNorm<Eigen::Infinity>() > kMaxPoseMetres)
    return Status::Error(strformat("%s:%d: translation %g beyond %g m (not a pose of a scene)", path.c_str(),
                                   line_no, t.lpNorm<Eigen::Infinity>(), kMaxPoseMetres));
  return Status::Ok();
}

}  // namespace

Status ParseTrajectoryFormat(const std::string& name, TrajectoryFormat* format) {
  if (name == "tum")
    *format = TrajectoryFormat::kTum;
  else if (name == "kitti")
    *format = TrajectoryFormat::kKitti;
  else
    return Status::Error(strformat("unknown trajectory format '%s' (expected tum or kitti)", name.c_str()));
  return Status::Ok();
}

Status ReadTumTrajectory(const std::string& path, Trajectory* out) {
  Trajectory t;
  SURE_CORE_RETURN_IF_ERROR(
      for_each_row(path, 8, "timestamp tx ty tz qx qy qz qw", [&](int line_no, const std::vector<double>& v) {
        const Eigen::Quaterniond q(v[7], v[4], v[5], v[6]);  // w, x, y, z
        const double n = q.norm();
        if (n < 1e-12) return Status::Error(strformat("%s:%d: zero quaternion", path.c_str(), line_no));
        Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
        T.linear() = q.normalized().toRotationMatrix();
        T.translation() = Eigen::Vector3d(v[1], v[2], v[3]);
        SURE_CORE_RETURN_IF_ERROR(CheckTranslation(path, line_no, T.translation()));
        t.stamps.push_back(v[0]);
        t.poses.push_back(T);
        return Status::Ok();
      }));
  if (t.poses.empty()) return Status::Error(strformat("%s: no poses", path.c_str()));
  *out = std::move(t);
  return Status::Ok();
}

Status ReadKittiTrajectory(const std::string& path, Trajectory* out) {
  Trajectory t;
  SURE_CORE_RETURN_IF_ERROR(
      for_each_row(path, 12, "row-major 3x4 pose", [&](int line_no, const std::vector<double>& v) {
        Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
        for (int r = 0; r < 3; ++r)
          for (int c = 0; c < 4; ++c) T.matrix()(r, c) = v[4 * r + c];
        SURE_CORE_RETURN_IF_ERROR(CheckTranslation(path, line_no, T.translation()));
        t.poses.push_back(T);
        return Status::Ok();
      }));
  if (t.poses.empty()) return Status::Error(strformat("%s: no poses", path.c_str()));
  *out = std::move(t);
  return Status::Ok();
}

Status ReadTrajectory(const std::string& path, TrajectoryFormat format, Trajectory* out) {
  return format == TrajectoryFormat::kTum ? ReadTumTrajectory(path, out) : ReadKittiTrajectory(path, out);
}

Status WriteTumTrajectory(const std::string& path, const Trajectory& traj) {
  if (traj.stamps.size() != traj.poses.size())
    return Status::Error(strformat("TUM output '%s' needs one timestamp per pose (%zu stamps, %zu poses)",
                                   path.c_str(), traj.stamps.size(), traj.poses.size()));
  std::string out = "# timestamp tx ty tz qx qy qz qw\n";
  char buf[512];
  for (size_t k = 0; k < traj.poses.size(); ++k) {
    const Eigen::Isometry3d& T = traj.poses[k];
    const Eigen::Quaterniond q(T.linear());
    const Eigen::Vector3d p = T.translation();
    std::snprintf(buf, sizeof buf, "%.17g %.17g %.17g %.17g %.17g %.17g %.17g %.17g\n", traj.stamps[k], p.x(),
                  p.y(), p.z(), q.x(), q.y(), q.z(), q.w());
    out += buf;
  }
  return WriteFileAtomic(path, out);
}

std::string KittiLine(const Eigen::Isometry3d& T) {
  std::string out;
  char buf[64];
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 4; ++c) {
      std::snprintf(buf, sizeof buf, r == 2 && c == 3 ? "%.17g\n" : "%.17g ", T.matrix()(r, c));
      out += buf;
    }
  return out;
}

Status WriteKittiTrajectory(const std::string& path, const Trajectory& traj) {
  std::string out;
  for (const Eigen::Isometry3d& T : traj.poses) out += KittiLine(T);
  return WriteFileAtomic(path, out);
}

Status WriteTrajectory(const std::string& path, TrajectoryFormat format, const Trajectory& traj) {
  return format == TrajectoryFormat::kTum ? WriteTumTrajectory(path, traj) : WriteKittiTrajectory(path, traj);
}

}  // namespace sure::core
