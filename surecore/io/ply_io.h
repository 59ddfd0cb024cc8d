// PLY point clouds: vertex x, y, z (float or double) with optional red, green, blue (uchar). Reads ASCII and
// binary little/big endian, any scalar property types, skipping unknown vertex properties; elements after the
// vertices (faces) are ignored. Writes float xyz (+ uchar rgb), binary little endian or ASCII, atomically.
#pragma once

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "surecore/status.h"

namespace sure::core {

struct PointCloud {
  std::vector<Eigen::Vector3d> points;
  std::vector<std::array<uint8_t, 3>> colors;  // empty or one per point
};

Status ReadPly(const std::string& path, PointCloud* out);
Status WritePly(const std::string& path, const PointCloud& cloud, bool binary = true);

}  // namespace sure::core
