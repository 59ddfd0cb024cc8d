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

// A minimal valid folder (replacing `dir`): a camera sliding 2 cm per frame in front of a wall at 2 m, 8
// frames of 32 × 24, depth as PFM.
inline void write_wall_predictions(const std::filesystem::path& dir) {
  std::filesystem::remove_all(dir);
  const int w = 32, h = 24, n = 8;
  write_text(dir / "meta.json", meta_json(w, h, 30, 30, 16, 12));
  std::vector<int> idx;
  std::vector<Eigen::Isometry3d> poses;
  for (int k = 0; k < n; ++k) {
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.translation() = Eigen::Vector3d(0.02 * k, 0, 0);
    idx.push_back(k);
    poses.push_back(T);
    write_pfm(dir / "depth" / frame_name(k, ".pfm"), w, h, std::vector<float>(w * h, 2.0f));
  }
  write_text(dir / "poses.tum", tum_text(idx, poses));
}

}  // namespace sure::test
