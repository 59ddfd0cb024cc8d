// The 7-Scenes frames under ../shared/data/7scenes-700, read the same way by every suite that uses them:
// frame-NNNNNN.pose.txt (world_T_cam, 4 × 4 row-major), .depth.png (16-bit millimetres; 0 and 65535 mark no
// depth) and .color.jpg (through the program's one RGB reader, runtime/image/image.h). What a caller makes of
// the millimetres (metres, invalid as 0 or NaN, a range cut) stays with the caller.
#pragma once

#include <Eigen/Geometry>
#include <cstdint>
#include <cstdio>
#include <fstream>
#include <string>
#include <vector>

#include "runtime/image/image.h"
#include "surecore/camera.h"
#include "surecore/io/image_io.h"
#include "surecore/lie.h"
#include "tests/test_support.h"

namespace sure::test::seven_scenes {

inline const std::string kDir = "data/7scenes-700";
inline const sure::core::Pinhole kIntrinsics{585.0, 585.0, 320.0, 240.0};  // camera-intrinsics.txt, 640 × 480

// <dir>/frame-<frame, 6 digits>.<what>, what = "pose.txt", "depth.png" or "color.jpg"; dir defaults to the
// shared copy.
inline std::string FramePath(int frame, const char* what, const std::string& dir = "") {
  char name[64];
  std::snprintf(name, sizeof name, "/frame-%06d.%s", frame, what);
  return (dir.empty() ? (shared_dir() / kDir).string() : dir) + name;
}

// The pose, its rotation re-orthonormalised (the files carry 7 digits); false unless the file holds 16
// numbers.
inline bool ReadPose(const std::string& path, Eigen::Isometry3d* T) {
  std::ifstream f(path);
  Eigen::Matrix4d M;
  for (int k = 0; k < 16 && f; ++k) f >> M(k / 4, k % 4);
  if (!f) return false;
  *T = Eigen::Isometry3d::Identity();
  T->linear() = sure::core::so3_orthonormalize(M.topLeftCorner<3, 3>());
  T->translation() = M.topRightCorner<3, 1>();
  return true;
}

// Every step-th pixel of every step-th row of a depth map, in millimetres; *w × *h is the subsampled size.
inline bool ReadDepthMm(const std::string& path, int step, std::vector<uint16_t>* mm, int* w, int* h) {
  sure::core::Image16 im;
  if (!sure::core::ReadPng16(path, &im).ok()) return false;
  *w = im.w / step;
  *h = im.h / step;
  mm->resize(static_cast<size_t>(*w) * *h);
  for (int y = 0; y < *h; ++y)
    for (int x = 0; x < *w; ++x)
      (*mm)[static_cast<size_t>(y) * *w + x] = im.data[static_cast<size_t>(y * step) * im.w + x * step];
  return true;
}

// Every step-th pixel of every step-th row of a colour frame.
inline bool ReadColor(const std::string& path, int step, sure::ImageU8* out) {
  sure::ImageU8 im;
  if (!sure::load_image(path, &im).ok()) return false;
  if (step == 1) {
    *out = std::move(im);
    return true;
  }
  out->width = im.width / step;
  out->height = im.height / step;
  out->rgb.resize(static_cast<size_t>(out->width) * out->height * 3);
  for (int y = 0; y < out->height; ++y)
    for (int x = 0; x < out->width; ++x)
      for (int c = 0; c < 3; ++c)
        out->rgb[(static_cast<size_t>(y) * out->width + x) * 3 + c] = im.pixel(x * step, y * step)[c];
  return true;
}

}  // namespace sure::test::seven_scenes
