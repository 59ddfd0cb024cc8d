// Scalar reference: for each head and query, scores for every visible key, a two-pass softmax and the
// weighted sum of values, accumulated in double. Keeps one row of scores (nk values), never the whole matrix.
#include <cmath>
#include <limits>
#include <vector>

#include "kernels/attention/attention.h"
#include "kernels/attention/attention_kernels.h"

namespace sure::kernels {
namespace {

struct KeyRef {
  const KvSegment* seg;
  int64_t t;
};

// Element i of head h of token t of K or V (base = the segment's k or v).
double load(const AttentionArgs& a, const void* base, const KvSegment& seg, int64_t t, int h, int64_t i) {
  const int64_t index = t * seg.ld_token + int64_t(h) * a.head_dim + i;
  if (a.kv_type == KvType::f32) return static_cast<const float*>(base)[index];
  if (a.kv_type == KvType::bf16) return bf16_to_f32(static_cast<const uint16_t*>(base)[index]);
  const int8_t* row = static_cast<const int8_t*>(base) + t * seg.ld_token;
  return double(float(row[int64_t(h) * a.head_dim + i]) * kv_q8_scale(row, a.heads, a.head_dim, h));
}

}  // namespace

void attention_reference(const AttentionArgs& a) {
  std::vector<KeyRef> keys;
  for (int s = 0; s < a.nseg; ++s)
    for (int64_t t = 0; t < a.segments[s].tokens; ++t) keys.push_back({&a.segments[s], t});
  const int64_t nk = static_cast<int64_t>(keys.size());
  const int64_t d = a.head_dim;
  std::vector<double> score(nk), acc(d);
  for (int h = 0; h < a.heads; ++h) {
    for (int64_t q = 0; q < a.nq; ++q) {
      const float* qv = a.q + q * a.q_ld + h * d;
      double mx = -std::numeric_limits<double>::infinity();
      for (int64_t j = 0; j < nk; ++j) {
        if (!detail::key_visible(a.mask, q, j, nk)) {
          score[j] = -std::numeric_limits<double>::infinity();
          continue;
        }
        const KvSegment& g = *keys[j].seg;
        double s = 0;
        for (int64_t i = 0; i < d; ++i) s += static_cast<double>(qv[i]) * load(a, g.k, g, keys[j].t, h, i);
        score[j] = s * a.scale;
        mx = std::max(mx, score[j]);
      }
      float* o = a.out + q * a.out_ld + h * d;
      if (mx == -std::numeric_limits<double>::infinity()) {
        for (int64_t i = 0; i < d; ++i) o[i] = 0.0f;
        continue;
      }
      double sum = 0;
      for (int64_t i = 0; i < d; ++i) acc[i] = 0;
      for (int64_t j = 0; j < nk; ++j) {
        if (score[j] == -std::numeric_limits<double>::infinity()) continue;
        const double p = std::exp(score[j] - mx);
        sum += p;
        const KvSegment& g = *keys[j].seg;
        for (int64_t i = 0; i < d; ++i) acc[i] += p * load(a, g.v, g, keys[j].t, h, i);
      }
      for (int64_t i = 0; i < d; ++i) o[i] = static_cast<float>(acc[i] / sum);
    }
  }
}

}  // namespace sure::kernels
