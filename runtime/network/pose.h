// Decoding LingBot-Map's pose encoding (utils/pose_enc.py, utils/rotation.py; spec §3.4).
//   pose_enc = [t(3), q = (x, y, z, w) scalar-last, not normalised (4), fov_h, fov_w]   (radians)
//   c2w = [R(q) | t]: camera-to-world, OpenCV camera axes, world = the first frame's camera
//   R(q): PyTorch3D quaternion_to_matrix with two_s = 2 / |q|²
//   K = [[fx, 0, W/2], [0, fy, H/2], [0, 0, 1]],  fx = (W/2) / tan(fov_w/2),  fy = (H/2) / tan(fov_h/2)
// Evaluated in fp32 like the official code.
#pragma once

namespace sure {

// pose_enc [9] -> c2w [3, 4] row-major, K [3, 3] row-major, for an image of height × width pixels.
void decode_pose(const float* pose_enc, int height, int width, float* c2w, float* K);

}  // namespace sure
