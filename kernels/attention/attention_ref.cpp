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

double load(const void* base, KvType type, int64_t index) {
  if (type == KvType::f32) return static_cast<const float*>(base)[index];
  return bf16_to_f32(static_cast<const uint16_t*>(base)[index]);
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
        const int64_t base = keys[j].t * keys[j].seg->ld_token + h * d;
        double s = 0;
        for (int64_t i = 0; i < d; ++i)
          s += static_cast<double>(qv[i]) * load(keys[j].seg->k, a.kv_type, base + i);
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
        const int64_t base = keys[j].t * keys[j].seg->ld_token + h * d;
        for (int64_t i = 0; i < d; ++i) acc[i] += p * load(keys[j].seg->v, a.kv_type, base + i);
      }
      for (int64_t i = 0; i < d; ++i) o[i] = static_cast<float>(acc[i] / sum);
    }
  }
}

}  // namespace sure::kernels
