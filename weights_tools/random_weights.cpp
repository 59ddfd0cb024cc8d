#include "weights_tools/random_weights.h"

#include <cmath>
#include <vector>

#include "weights_tools/convert.h"
#include "weights_tools/surew_writer.h"

namespace sure::wt {
namespace {

uint64_t splitmix64(uint64_t* s) {
  uint64_t z = (*s += 0x9E3779B97F4A7C15ull);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

uint64_t fnv1a(const std::string& s) {
  uint64_t h = 0xcbf29ce484222325ull;
  for (unsigned char c : s) h = (h ^ c) * 0x100000001b3ull;
  return h;
}

bool ends_with(const std::string& s, const char* suffix) {
  const size_t n = std::char_traits<char>::length(suffix);
  return s.size() >= n && s.compare(s.size() - n, n, suffix) == 0;
}
bool contains(const std::string& s, const char* part) {
  return s.find(part) != std::string::npos;
}

struct Init {
  enum Kind { normal, uniform } kind = normal;
  float mean = 0, scale = 1;  // normal: mean + scale * z; uniform: [mean, mean + scale)
};

Init init_for(const TensorSpec& t) {
  const std::string& n = t.name;
  if (ends_with(n, "gamma")) return {Init::uniform, 0.3f, 0.4f};
  if (ends_with(n, "bias")) return {Init::normal, 0.0f, 0.1f};
  if (ends_with(n, "pos_embed") || ends_with(n, "empty_pose_tokens")) return {Init::normal, 0.0f, 0.5f};
  if (ends_with(n, "weight") && t.shape.size() >= 2) {
    int64_t fan = 1;
    for (size_t d = 1; d < t.shape.size(); ++d) fan *= t.shape[d];
    if (contains(n, "resize_layers.0.") || contains(n, "resize_layers.1."))
      fan = t.shape[0];  // ConvTranspose
    float scale = 1.0f / std::sqrt(static_cast<float>(std::max<int64_t>(fan, 1)));
    if (ends_with(n, "poseLN_modulation.1.weight")) scale *= 0.5f;
    if (ends_with(n, "pose_branch.fc2.weight")) scale *= 0.15f;
    if (ends_with(n, "output_conv2.2.weight")) scale *= 0.3f;
    return {Init::normal, 0.0f, scale};
  }
  if (ends_with(n, "weight")) return {Init::normal, 1.0f, 0.2f};  // LayerNorm
  return {Init::normal, 0.0f, 1.0f};                              // tokens
}

// The next m values of the tensor (state advances), as init says.
void fill(const Init& init, uint64_t* state, int64_t m, float* out) {
  // Irwin-Hall(4) of 16-bit uniforms: mean 4*32767.5, variance 4*(65536^2-1)/12.
  const float ih_mean = 4 * 32767.5f,
              ih_inv_std = 1.0f / std::sqrt(4.0f * (65536.0f * 65536.0f - 1.0f) / 12.0f);
  for (int64_t j = 0; j < m; ++j) {
    const uint64_t r = splitmix64(state);
    if (init.kind == Init::uniform) {
      out[j] = init.mean + init.scale * static_cast<float>(r >> 40) * (1.0f / 16777216.0f);
    } else {
      const float s =
          static_cast<float>((r & 0xFFFF) + ((r >> 16) & 0xFFFF) + ((r >> 32) & 0xFFFF) + (r >> 48));
      out[j] = init.mean + init.scale * (s - ih_mean) * ih_inv_std;
    }
  }
}

}  // namespace

Status write_random(const Arch& arch, const std::string& out, DType dtype, uint64_t seed) {
  SURE_RETURN_IF_ERROR(validate_arch(arch));
  if (dtype != DType::f32 && dtype != DType::bf16 && dtype != DType::q8)
    return Status::Error("random: dtype must be f32, bf16 or q8");
  const auto specs = expected_tensors(arch);
  std::vector<SurewEntry> entries;
  for (const auto& s : specs) entries.push_back({s.name, stored_dtype(s, dtype), s.shape});
  SurewWriter w;
  SURE_RETURN_IF_ERROR(w.begin(out, arch, entries));

  constexpr int64_t kChunk = 1 << 20;
  std::vector<float> buf(kChunk);
  std::vector<uint16_t> half(kChunk);
  for (size_t i = 0; i < specs.size(); ++i) {
    const Init init = init_for(specs[i]);
    uint64_t state = seed ^ fnv1a(specs[i].name);
    const int64_t n = numel(specs[i].shape);
    const bool fix_pose_bias = ends_with(specs[i].name, "pose_branch.fc2.bias");
    // q8 quantises whole rows: the tensor in one chunk (the same values as in chunks: one RNG stream).
    const int64_t chunk = entries[i].dtype == DType::q8 ? std::max<int64_t>(n, 1) : kChunk;
    if (int64_t(buf.size()) < chunk) buf.resize(size_t(chunk));
    for (int64_t start = 0; start < n; start += chunk) {
      const int64_t m = std::min(chunk, n - start);
      fill(init, &state, m, buf.data());
      if (fix_pose_bias)
        for (int64_t j = 6; j < 9 && j < m; ++j) buf[j] = 0.25f;
      if (entries[i].dtype == DType::q8) {
        SURE_RETURN_IF_ERROR(w.write_q8(buf.data(), entries[i].shape));
      } else if (entries[i].dtype == DType::f32) {
        SURE_RETURN_IF_ERROR(w.write(buf.data(), static_cast<uint64_t>(m) * 4));
      } else {
        convert_dtype(DType::f32, buf.data(), entries[i].dtype, half.data(), m);
        SURE_RETURN_IF_ERROR(w.write(half.data(), static_cast<uint64_t>(m) * 2));
      }
    }
  }
  return w.finish();
}

}  // namespace sure::wt
