// Reader of the predictions folder of `suremap correct` (issue 5; docs/io.md):
//   DIR/meta.json      {"width": W, "height": H, "fx": .., "fy": .., "cx": .., "cy": .., "depth_scale": 1000}
//                      (depth PNG value / depth_scale = metres; depth_scale defaults to 1000)
//   DIR/intrinsics.txt optional per-frame intrinsics, one line "index fx fy cx cy" for every frame
//   DIR/poses.tum      camera-to-world poses, TUM format, the timestamp being the frame index
//   DIR/depth/%06d.png (16-bit; 0 and 65535 invalid) or DIR/depth/%06d.pfm (float32 metres), one per index
//                      (both present is ambiguous, an error; likewise an image in two formats)
//   DIR/images/%06d.jpg|png         optional colour for the point cloud (W × H)
//   DIR/sigma/%06d_u.pfm, %06d_v.pfm optional log-variance maps (W × H)
//   DIR/windows/<name>/poses.tum    optional keyframe-window predictions: timestamps = global frame indices,
//   DIR/windows/<name>/depth/%06d.png|pfm  poses in the window's own frame and scale; applied as if the
//                                   window inference completed when its last frame was streamed
//   DIR/descriptors/%06d.bin        optional float32 vectors for loop-closure retrieval (raw little-endian,
//                                   any length; LoadFrame fills StreamFrame::descriptor)
// Open() checks the structure and every file's presence and size; Validate() also decodes every map (NaN or
// infinite depth is an error) so a command can refuse bad input before it writes anything.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <map>
#include <string>
#include <vector>

#include "apps/suremap/common/stream_frame.h"
#include "runtime/format/status.h"
#include "surecore/camera.h"

namespace sure::app {

struct PredictionsMeta {
  int width = 0, height = 0;
  double fx = 0, fy = 0, cx = 0, cy = 0;
  double depth_scale = 1000.0;
};

struct WindowSpec {
  std::string name, dir;
  std::vector<int> frames;
  std::vector<Eigen::Isometry3d> world_T_cam;
  std::vector<std::string> depth_files;
};

struct PredictionsDir {
  std::string dir;
  PredictionsMeta meta;
  std::vector<int> frames;  // frame indices (poses.tum timestamps), strictly ascending
  std::vector<Eigen::Isometry3d> world_T_cam;
  std::vector<std::string> depth_files, image_files, sigma_u_files, sigma_v_files, descriptor_files;
  std::map<int, core::Pinhole> intrinsics;  // per-frame intrinsics from intrinsics.txt
  std::vector<WindowSpec> windows;          // sorted by last frame
  bool has_images() const { return !image_files.empty(); }
  bool has_sigma() const { return !sigma_u_files.empty(); }
  bool has_descriptors() const { return !descriptor_files.empty(); }
  core::Pinhole K(int frame) const;
};

Status OpenPredictions(const std::string& dir, PredictionsDir* out);
// Decodes every depth / sigma / image / window map once (sizes, NaN, readability).
Status ValidatePredictions(const PredictionsDir& p);
// Frame k (position in p.frames).
Status LoadFrame(const PredictionsDir& p, int k, StreamFrame* f);
Status LoadWindow(const PredictionsDir& p, const WindowSpec& w, WindowPrediction* out);
// A descriptor file: raw little-endian float32 values (≥ 1, all finite).
Status LoadDescriptor(const std::string& path, std::vector<float>* d);
// Depth map (PNG or PFM by extension) in metres; invalid pixels 0; non-finite values are an error.
Status LoadDepth(const std::string& path, const PredictionsMeta& meta, std::vector<float>* depth);

}  // namespace sure::app
