// Random weights for any architecture (full size included), streamed to a .surew file so that speed and
// memory can be measured without the real checkpoint. Deterministic in (arch, dtype, seed).
//
// Initialisation (the golden tiny case's scheme): linear/conv weights N(0, 1/fan_in) (ConvTranspose: fan =
// in_channels), biases N(0, 0.1^2), LayerNorm weights 1 + N(0, 0.2^2), LayerScale gammas U(0.3, 0.7), special
// tokens N(0, 1), pos_embed and empty_pose_tokens N(0, 0.5^2); pose_branch.fc2.bias has q_w and both FoV
// entries at 1/4. Normals are Irwin-Hall(4) approximations (unit variance, tails cut at 3.5 sigma).
#pragma once

#include <cstdint>
#include <string>

#include "runtime/format/arch.h"
#include "runtime/format/dtype.h"
#include "runtime/format/status.h"

namespace sure::wt {

// dtype as in ConvertOptions: f32, bf16 for rank>=2 weights with the rest f32, or q8 (stored_dtype).
Status write_random(const Arch& arch, const std::string& out, DType dtype, uint64_t seed);

}  // namespace sure::wt
