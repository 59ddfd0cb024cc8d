// Trajectory files (camera-to-world poses).
//   TUM:   "timestamp tx ty tz qx qy qz qw" per line (Hamilton quaternion stored x y z w); '#' comments.
//   KITTI: 12 numbers per line, the row-major top 3×4 of the pose; no timestamps.
// Readers reject malformed lines, non-finite numbers, zero quaternions and translations beyond
// kMaxPoseMetres with the file and line in the message. Writers print 17 significant digits (exact round trip) and write atomically.
#pragma once

#include <Eigen/Geometry>
#include <string>
#include <vector>

#include "surecore/status.h"

namespace sure::core {

// The largest |translation component| a pose file may hold [m] (TUM, KITTI, g2o): beyond any georeferenced
// coordinate (UTM northings reach 1e7 m, Earth-centred ones 6.4e6 m), and small enough that squares, float
// maps and sums of many poses stay finite.
constexpr double kMaxPoseMetres = 1e8;

enum class TrajectoryFormat { kTum, kKitti };

struct Trajectory {
  std::vector<double> stamps;            // empty for KITTI
  std::vector<Eigen::Isometry3d> poses;  // world_T_cam
  bool has_stamps() const { return !stamps.empty(); }
  size_t size() const { return poses.size(); }
};

Status ParseTrajectoryFormat(const std::string& name, TrajectoryFormat* format);  // "tum" | "kitti"

Status ReadTumTrajectory(const std::string& path, Trajectory* out);
Status ReadKittiTrajectory(const std::string& path, Trajectory* out);
Status ReadTrajectory(const std::string& path, TrajectoryFormat format, Trajectory* out);

Status WriteTumTrajectory(const std::string& path, const Trajectory& traj);  // needs one stamp per pose
Status WriteKittiTrajectory(const std::string& path, const Trajectory& traj);
// One KITTI line (row-major 3×4, "%.17g", newline): what WriteKittiTrajectory writes per pose.
std::string KittiLine(const Eigen::Isometry3d& T);
Status WriteTrajectory(const std::string& path, TrajectoryFormat format, const Trajectory& traj);

}  // namespace sure::core
