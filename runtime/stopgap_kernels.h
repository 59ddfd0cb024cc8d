// TEMPORARY (network helper nA): scalar stand-ins for kernels/rope and kernels/attention with the contract's
// names and signatures, used only until those families land; then the includes switch and this file is
// deleted.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <vector>

#include "kernels/gemm/gemm.h"

namespace sure::kernels {

enum class KvType { f32, bf16 };
struct KvSegment {
  const void* k;
  const void* v;
  int64_t tokens;
  int64_t ld_token;
};
struct AttentionMask {
  const uint8_t* dense = nullptr;
  int64_t ld = 0;
  int q_block = 0, k_block = 0;
  int q_block_offset = 0;
};
struct AttentionArgs {
  const float* q;
  int64_t q_ld;
  int64_t nq;
  int heads;
  int head_dim;
  const KvSegment* segments;
  int nseg;
  KvType kv_type;
  float scale;
  const AttentionMask* mask;
  float* out;
  int64_t out_ld;
};

inline void attention(const AttentionArgs& a, int /*threads*/) {
  const int D = a.head_dim;
  std::vector<double> acc(D);
  auto load = [&](const void* base, int64_t idx) {
    return a.kv_type == KvType::f32 ? static_cast<const float*>(base)[idx]
                                    : bf16_to_f32(static_cast<const uint16_t*>(base)[idx]);
  };
  for (int64_t qi = 0; qi < a.nq; ++qi)
    for (int h = 0; h < a.heads; ++h) {
      const float* q = a.q + qi * a.q_ld + h * D;
      double m = -1e300, l = 0;
      std::fill(acc.begin(), acc.end(), 0.0);
      for (int s = 0; s < a.nseg; ++s) {
        const KvSegment& g = a.segments[s];
        for (int64_t t = 0; t < g.tokens; ++t) {
          const int64_t base = t * g.ld_token + h * D;
          double dot = 0;
          for (int d = 0; d < D; ++d) dot += static_cast<double>(q[d]) * load(g.k, base + d);
          dot *= a.scale;
          const double mn = std::max(m, dot);
          const double corr = std::exp(m - mn), p = std::exp(dot - mn);
          l = l * corr + p;
          for (int d = 0; d < D; ++d) acc[d] = acc[d] * corr + p * load(g.v, base + d);
          m = mn;
        }
      }
      float* o = a.out + qi * a.out_ld + h * D;
      for (int d = 0; d < D; ++d) o[d] = l > 0 ? static_cast<float>(acc[d] / l) : 0.0f;
    }
}

inline void rope_rotate_half_2d(float* x, int64_t T, int heads, int D, int64_t ld, const float* cos,
                                const float* sin) {
  const int q = D / 4, half = D / 2;
  for (int64_t t = 0; t < T; ++t)
    for (int h = 0; h < heads; ++h)
      for (int hh = 0; hh < 2; ++hh) {
        float* p = x + t * ld + h * D + hh * half;
        for (int j = 0; j < q; ++j) {
          const float c = cos[t * half + hh * q + j], s = sin[t * half + hh * q + j];
          const float a = p[j], b = p[q + j];
          p[j] = a * c - b * s;
          p[q + j] = b * c + a * s;
        }
      }
}

inline void rope_interleaved(float* x, int64_t T, int heads, int D, int64_t ld, const float* cos,
                             const float* sin) {
  const int half = D / 2;
  for (int64_t t = 0; t < T; ++t)
    for (int h = 0; h < heads; ++h) {
      float* p = x + t * ld + h * D;
      for (int i = 0; i < half; ++i) {
        const float c = cos[t * half + i], s = sin[t * half + i];
        const float a = p[2 * i], b = p[2 * i + 1];
        p[2 * i] = a * c - b * s;
        p[2 * i + 1] = b * c + a * s;
      }
    }
}

}  // namespace sure::kernels
