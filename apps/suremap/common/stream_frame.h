// The vocabulary every suremap layer shares: one streamed prediction, one keyframe-window prediction and the
// map-point stream, as plain data (no surecore state behind them).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "surecore/camera.h"

namespace sure::app {

// One streamed prediction, owning its buffers.
struct StreamFrame {
  Eigen::Isometry3d world_T_cam = Eigen::Isometry3d::Identity();  // raw backbone c2w
  core::Pinhole K;
  int w = 0, h = 0;
  std::vector<float> depth;                 // [h·w] z-depth
  std::vector<float> log_var_u, log_var_v;  // optional [h·w] log σ² of the backward flow
  std::vector<uint8_t> rgb;                 // optional [h·w·3] colour for the map
  std::vector<float> descriptor;            // optional global descriptor for loop retrieval (cfg.loop)
};

// A keyframe-window prediction (poses in the window's own frame and scale).
struct WindowPrediction {
  std::string name;
  std::vector<int> frames;  // global frame indices, ascending
  std::vector<Eigen::Isometry3d> world_T_cam;
  int w = 0, h = 0;
  std::vector<std::vector<float>> depth;         // [h·w] each
  std::vector<std::vector<float>> stream_depth;  // optional [h·w] each: the stream's depth of these frames
};

// The map as a stream: every point (world frame) and its colour, in frame order. A MapReader visits them all
// and returns false (with *error) when the points cannot be read back.
using MapVisitor = std::function<void(const Eigen::Vector3f&, const std::array<uint8_t, 3>&)>;
using MapReader = std::function<bool(const MapVisitor& visit, std::string* error)>;

}  // namespace sure::app
