#include "apps/suremap/common/cli_util.h"

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <sstream>

#include "runtime/format/json.h"
#include "runtime/image/image.h"
#include "surecore/eval/eval_ate.h"
#include "surecore/io/atomic_file.h"
#include "surecore/io/image_io.h"

namespace sure::app {

std::string GetRenamed(cli::Args& args, std::string_view name, std::string_view old_name,
                       std::string_view fallback) {
  const std::string old_value = args.get(old_name, fallback);  // read either way: never an unknown flag
  return args.has(name) ? args.get(name) : old_value;
}

bool ParseInt(const std::string& s, long lo, long hi, int* out) {
  try {
    size_t used = 0;
    const long v = std::stol(s, &used);
    if (used != s.size() || v < lo || v > hi) return false;
    *out = static_cast<int>(v);
    return true;
  } catch (...) {
    return false;
  }
}

bool ParseIntList(const std::string& s, long lo, long hi, std::vector<int>* out) {
  out->clear();
  if (s.empty() || s.back() == ',') return false;
  std::stringstream ss(s);
  for (std::string item; std::getline(ss, item, ',');) {
    int v = 0;
    if (!ParseInt(item, lo, hi, &v) || std::find(out->begin(), out->end(), v) != out->end()) return false;
    out->push_back(v);
  }
  return true;
}

bool ParseDouble(const std::string& s, double lo, double hi, double* out) {
  try {
    size_t used = 0;
    const double v = std::stod(s, &used);
    if (used != s.size() || !std::isfinite(v) || v < lo || v > hi) return false;
    *out = v;
    return true;
  } catch (...) {
    return false;
  }
}

Status CheckOutputFile(const std::string& path, const std::string& what) {
  namespace fs = std::filesystem;
  std::error_code ec;
  if (fs::is_directory(path, ec)) return Status::Error(what + " " + path + " is a folder, not a file name");
  const fs::path parent = fs::path(path).parent_path();
  const std::string dir = parent.empty() ? "." : parent.string();
  if (!fs::is_directory(dir, ec))
    return Status::Error(what + " " + path + ": folder " + dir + " does not exist");
  if (::access(dir.c_str(), W_OK | X_OK) != 0)
    return Status::Error(what + " " + path + ": folder " + dir + " is not writable");
  return Status::Ok();
}

bool ReadMaxPixels(cli::Args& args) {
  const std::string s = args.get("max-pixels", std::to_string(kDefaultMaxImagePixels));
  try {
    size_t used = 0;
    const long long n = std::stoll(s, &used);
    if (used != s.size() || n < 1) return false;
    set_max_image_pixels(n);
    core::SetMaxImagePixels(n);
    return true;
  } catch (...) {
    return false;
  }
}

int UsageError(const char* command, const std::string& message) {
  std::fprintf(stderr, "suremap %s: %s\n", command, message.c_str());
  return 2;
}

int Fail(const char* command, const Status& st) {
  std::fprintf(stderr, "suremap %s: %s\n", command, st.message().c_str());
  return 1;
}

int BadInput(const char* command, const Status& st) {
  std::fprintf(stderr, "suremap %s: %s\n", command, st.message().c_str());
  return 2;
}

std::string ReportCommand(const std::string& report_path) {
  std::string text;
  if (!core::ReadFileToString(report_path, &text).ok()) return "";
  JsonValue v;
  if (!json_parse(text, &v).ok() || !v.is_object()) return "";
  const JsonValue* c = v.find("command");
  return c && c->is_string() ? c->as_string() : "";
}

Status CheckGroundTruth(const core::Trajectory& gt, const std::vector<double>& stamps,
                        const std::string& name) {
  if (stamps.size() < 2) return Status::Ok();  // no ATE is computed
  const core::Association pairs = core::AssociateTimestamps(gt.stamps, stamps);
  const long used = std::count_if(pairs.est_index.begin(), pairs.est_index.end(),
                                  [&](int i) { return stamps[i] >= stamps[1]; });
  if (used >= 3) return Status::Ok();
  return Status::Error(
      strformat("%s: %ld of its %zu poses match the %zu frames' stamps (%.6f ... %.6f) within "
                "0.01 s; at least 3 are needed (stamps: frame indices, or the image names' "
                "timestamps for run)",
                name.c_str(), used, gt.poses.size(), stamps.size(), stamps.front(), stamps.back()));
}

StageAte AteSim3(const std::vector<double>& stamps, const std::vector<Eigen::Isometry3d>& est,
                 const core::Trajectory& gt, double first_stamp) {
  const size_t n = std::min(stamps.size(), est.size());
  const core::Association pairs =
      core::AssociateTimestamps(gt.stamps, std::vector<double>(stamps.begin(), stamps.begin() + n));
  std::vector<Eigen::Vector3d> a, b;
  for (size_t k = 0; k < pairs.est_index.size(); ++k) {
    const int i = pairs.est_index[k];
    if (stamps[i] < first_stamp) continue;
    a.push_back(est[i].translation());
    b.push_back(gt.poses[pairs.ref_index[k]].translation());
  }
  StageAte r;
  if (a.size() < 3) {
    r.error = strformat("%zu poses after frame 0 match the frames' stamps, at least 3 are needed", a.size());
    return r;
  }
  Eigen::Matrix3Xd x(3, a.size()), y(3, b.size());
  for (size_t k = 0; k < a.size(); ++k) x.col(k) = a[k], y.col(k) = b[k];
  core::AteResult ate;
  if (const auto st = core::ComputeAtePositions(x, y, core::Alignment::kSim3, &ate); !st.ok()) {
    r.error = "the Sim(3) alignment failed: " + st.message();
    return r;
  }
  if (!std::isfinite(ate.stats.rmse)) {
    r.error = "the ATE is not finite";
    return r;
  }
  r.ok = true;
  r.pairs = ate.pairs;
  r.rmse = ate.stats.rmse;
  return r;
}

}  // namespace sure::app
