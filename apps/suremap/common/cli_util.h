// Small helpers shared by the suremap commands: strict number parsing and the one-line error convention
// (exit 2 for bad usage or bad input, exit 1 for a failure while running).
#pragma once

#include <Eigen/Geometry>
#include <string>
#include <vector>

#include "apps/command.h"
#include "runtime/format/status.h"
#include "surecore/io/trajectory_io.h"

namespace sure::app {

bool ParseInt(const std::string& s, long lo, long hi, int* out);
// The value of --name, else of its old spelling --old_name (kept working as an alias), else `fallback`.
std::string GetRenamed(cli::Args& args, std::string_view name, std::string_view old_name,
                       std::string_view fallback);
// A comma-separated list of distinct integers in [lo, hi] ("1,2"); false on an empty list, an empty item, a
// repeated value or any bad one.
bool ParseIntList(const std::string& s, long lo, long hi, std::vector<int>* out);
bool ParseDouble(const std::string& s, double lo, double hi, double* out);
// --max-pixels N: the pixel limit of every image reader (runtime/image and surecore/io; default 50 M, checked
// on the header before decoding). False on a bad value.
bool ReadMaxPixels(cli::Args& args);
// `path` can be created before any work: not a folder, its folder existing and writable. `what` names the
// option in the error ("--dump").
Status CheckOutputFile(const std::string& path, const std::string& what);
int UsageError(const char* command, const std::string& message);  // prints "suremap CMD: message", returns 2
int Fail(const char* command, const Status& st);                  // prints the status, returns 1
int BadInput(const char* command, const Status& st);              // prints the status, returns 2
// The "command" member of a previous report.json ("" when unreadable).
std::string ReportCommand(const std::string& report_path);

// Sim(3) ATE-RMSE of a stamped estimate against `gt` through surecore/eval/eval_ate.h: evo's timestamp
// association (0.01 s), pairs whose estimate stamp is < first_stamp dropped (frame 0 excluded), Umeyama.
// ok needs at least 3 pairs and a non-degenerate alignment; rmse is 0 when not ok.
struct StageAte {
  bool ok = false;
  int pairs = 0;
  double rmse = 0.0;  // [m]
  std::string error;  // why there is none (!ok)
};
// Checks, before any work, that `gt` associates (the rule of AteSim3) with at least 3 of `stamps` after the
// first (frame 0 is excluded from the ATE); the error names `name`.
Status CheckGroundTruth(const core::Trajectory& gt, const std::vector<double>& stamps,
                        const std::string& name);
StageAte AteSim3(const std::vector<double>& stamps, const std::vector<Eigen::Isometry3d>& est,
                 const core::Trajectory& gt, double first_stamp);

}  // namespace sure::app
