// File formats of the pipeline's inputs and outputs, as in-memory encoders (the writer in outputs.h makes
// them atomic) and strict readers whose errors name the file and the problem:
//   TUM trajectory   "stamp tx ty tz qx qy qz qw" per line, c2w, Hamilton quaternion stored x y z w;
//                    '#' comments and blank lines skipped
//   KITTI trajectory 12 numbers per line, row-major top 3×4 of the c2w pose
//   PLY              binary little-endian, float x y z + uchar red green blue per vertex
//   PNG              16-bit grey (depth; written here, zlib from Debian's libstb), 8-bit RGB (stb)
//   PFM              "Pf" greyscale float32, bottom-to-top rows, little-endian (negative scale)
// Adapter note: surecore's own trajectory / image formats (helper cB) were not there when this was written;
// these are self-contained and can be swapped for them.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "runtime/status.h"

namespace sure::app {

std::string EncodeTum(const std::vector<double>& stamps, const std::vector<Eigen::Isometry3d>& world_T_cam);
std::string EncodeKitti(const std::vector<Eigen::Isometry3d>& world_T_cam);
Status ReadTum(const std::string& path, std::vector<double>* stamps,
               std::vector<Eigen::Isometry3d>* world_T_cam);

std::string EncodePly(const std::vector<Eigen::Vector3f>& points,
                      const std::vector<std::array<uint8_t, 3>>& rgb);

std::string EncodePng16(int w, int h, const std::vector<uint16_t>& grey);
std::string EncodePngRgb(int w, int h, const std::vector<uint8_t>& rgb);
// 16-bit grey PNG (an 8-bit PNG is an error: depth must keep 16 bits).
Status ReadPng16(const std::string& path, int* w, int* h, std::vector<uint16_t>* grey);

std::string EncodePfm(int w, int h, const std::vector<float>& data);  // rows top to bottom in `data`
Status ReadPfm(const std::string& path, int* w, int* h, std::vector<float>* data);

Status ReadFile(const std::string& path, std::string* bytes);

}  // namespace sure::app
