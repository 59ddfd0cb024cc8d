// Writing a predictions folder (the `suremap correct` DIR layout) from the tests: meta.json, poses.tum,
// depth/%06d.pfm, sigma/%06d_u.pfm|_v.pfm, windows/<name>/{poses.tum, depth/%06d.pfm}.
#pragma once

#include <Eigen/Geometry>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

namespace sure::test {

inline std::string frame_name(int index, const char* suffix) {
  char b[64];
  std::snprintf(b, sizeof b, "%06d%s", index, suffix);
  return b;
}

inline void write_text(const std::filesystem::path& p, const std::string& s) {
  std::filesystem::create_directories(p.parent_path());
  std::ofstream(p, std::ios::binary) << s;
}

// PFM greyscale, little-endian, rows bottom to top; `data` rows top to bottom.
inline void write_pfm(const std::filesystem::path& p, int w, int h, const std::vector<float>& data) {
  std::filesystem::create_directories(p.parent_path());
  std::ofstream f(p, std::ios::binary);
  f << "Pf\n" << w << " " << h << "\n-1.0\n";
  for (int y = h - 1; y >= 0; --y)
    f.write(reinterpret_cast<const char*>(data.data() + static_cast<size_t>(y) * w), w * 4);
}

inline std::string tum_line(double stamp, const Eigen::Isometry3d& T) {
  const Eigen::Quaterniond q(T.linear());
  char b[256];
  std::snprintf(b, sizeof b, "%.6f %.9f %.9f %.9f %.9f %.9f %.9f %.9f\n", stamp, T.translation().x(),
                T.translation().y(), T.translation().z(), q.x(), q.y(), q.z(), q.w());
  return b;
}

inline std::string tum_text(const std::vector<int>& stamps, const std::vector<Eigen::Isometry3d>& T) {
  std::string s;
  for (size_t i = 0; i < T.size(); ++i) s += tum_line(stamps[i], T[i]);
  return s;
}

inline std::string meta_json(int w, int h, double fx, double fy, double cx, double cy) {
  char b[256];
  std::snprintf(b, sizeof b,
                "{\"width\": %d, \"height\": %d, \"fx\": %.6f, \"fy\": %.6f, \"cx\": %.6f, \"cy\": %.6f, "
                "\"depth_scale\": 1000}\n",
                w, h, fx, fy, cx, cy);
  return b;
}

}  // namespace sure::test
