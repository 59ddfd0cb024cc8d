// The built-in procedural scene of `suremap demo`: a textured box room with furniture boxes and one moving
// box, ray-cast per pixel, so depth, poses and the true optical flow are exact. The camera walks one loop
// around the room (it revisits its start). World and camera axes follow OpenCV (x right, y down, z forward);
// the floor is at y = +1.5 m.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <vector>

#include "surecore/camera.h"

namespace sure::app {

struct DemoSceneOptions {
  int width = 160, height = 120;  // image size [px]
  int frames = 360;               // frames of the loop
  double fx = 130.0;              // focal length [px]; cx, cy at the image centre
};

// One ray-cast frame.
struct DemoView {
  Eigen::Isometry3d world_T_cam = Eigen::Isometry3d::Identity();
  std::vector<float> depth;       // [h·w] z-depth [m], exact
  std::vector<uint8_t> rgb;       // [h·w·3] texture colour
  std::vector<uint8_t> moving;    // [h·w] 1 where the moving box is seen
  std::vector<float> flow_error;  // [h·w] |true flow − pose-depth-induced flow| to the previous frame [px]
};

class DemoScene {
 public:
  explicit DemoScene(const DemoSceneOptions& opt = {});
  const DemoSceneOptions& options() const { return opt_; }
  core::Pinhole intrinsics() const { return K_; }
  Eigen::Isometry3d pose(int frame) const;         // ground-truth camera-to-world
  Eigen::Vector3d moving_offset(int frame) const;  // translation of the moving box at `frame`
  // Renders frame `frame` (flow_error is 0 for frame 0 and wherever the static scene is seen).
  void Render(int frame, DemoView* view) const;

 private:
  struct Box {
    Eigen::Vector3d lo, hi;
    int material;
  };
  // Nearest hit along the ray (origin o, unit direction d) at frame `frame`: distance, surface point,
  // material, and whether it is the moving box.
  bool Cast(const Eigen::Vector3d& o, const Eigen::Vector3d& d, int frame, double* t, int* material,
            bool* moving) const;
  DemoSceneOptions opt_;
  core::Pinhole K_;
  Eigen::Vector3d room_lo_, room_hi_;
  std::vector<Box> boxes_;
  Box mover_;
};

}  // namespace sure::app
