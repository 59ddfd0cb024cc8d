#include "kernels/attention/attention.h"

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <vector>

#include "kernels/attention/attention_kernels.h"
#include "kernels/check.h"
#include "kernels/flops.h"
#include "kernels/parallel.h"
#include "kernels/profile/profile.h"

namespace sure::kernels {
namespace {

// The kernel name of this file's precondition messages (kernels/check.h).
constexpr char kKernel[] = "attention";

void check_args(const AttentionArgs& a) {
  const int64_t width = static_cast<int64_t>(a.heads) * a.head_dim;
  check(a.head_dim > 0, kKernel, "head_dim must be positive");
  check(a.q && a.out, kKernel, "q and out must not be null");
  check(a.q_ld >= width && a.out_ld >= width, kKernel, "q_ld and out_ld must be >= heads*head_dim");
  check(a.nseg >= 0 && (a.nseg == 0 || a.segments), kKernel, "segments must not be null when nseg > 0");
  int64_t nk = 0;
  for (int s = 0; s < a.nseg; ++s) {
    const KvSegment& g = a.segments[s];
    check(g.tokens >= 0, kKernel, "segment token count must be >= 0");
    const int64_t row = a.kv_type == KvType::q8 ? kv_row_bytes(KvType::q8, a.heads, a.head_dim) : width;
    check(g.tokens == 0 || (g.k && g.v && g.ld_token >= row), kKernel,
          "a non-empty segment needs k, v and ld_token >= heads*head_dim (q8: heads*(head_dim+4) bytes)");
    nk += g.tokens;
  }
  if (a.mask && a.mask->dense)
    check(a.mask->ld >= nk, kKernel, "dense mask ld must be >= the total key count");
}

bool fast_head_dim(const AttentionArgs& a) {
  return detail::attention_fast_head_dim(a.head_dim);
}
[[maybe_unused]] bool bf16_dot_call(const AttentionArgs& a) {  // unused where no bf16-dot variant is built
  return a.bf16_dot && a.kv_type == KvType::bf16 && (a.head_dim == 64 || a.head_dim == 128);
}
[[maybe_unused]] bool q8_dot_call(const AttentionArgs& a) {  // unused where no integer-dot variant is built
  return a.kv_type == KvType::q8 && fast_head_dim(a);
}
bool any_call(const AttentionArgs&) {
  return true;
}

// AVX-512 CPUs without VNNI run q8 K/V on attention_flash__avx512 (fp32 products), listed before the int16
// AVX2 one.
// clang-format off
constexpr AttentionVariant kVariants[] = {
    SURE_IF_AVX512({{"attention_i8dot__avx512vnni", Isa::avx512, Feature::avx512_vnni},
                    detail::attention_task__avx512vnni_i8, q8_dot_call, AttnDot::i8})
    SURE_IF_AVX512({{"attention_i16dot__avx512vnni", Isa::avx512, Feature::avx512_vnni},
                    detail::attention_task__avx512vnni, q8_dot_call, AttnDot::i16})
    SURE_IF_AVX512({{"attention_bf16dot__avx512bf16", Isa::avx512, Feature::avx512_bf16},
                    detail::attention_task__avx512bf16, bf16_dot_call, AttnDot::bf16})
    SURE_IF_AVX512({{"attention_flash__avx512", Isa::avx512}, detail::attention_task__avx512, fast_head_dim,
                    AttnDot::f32})
    SURE_IF_AVX2({{"attention_i8dot__avx2vnni", Isa::avx2, Feature::avx_vnni},
                  detail::attention_task__avx2vnni_i8, q8_dot_call, AttnDot::i8})
    SURE_IF_AVX2({{"attention_i16dot__avx2", Isa::avx2}, detail::attention_task__avx2i16, q8_dot_call,
                  AttnDot::i16})
    SURE_IF_AVX2({{"attention_flash__avx2", Isa::avx2}, detail::attention_task__avx2, fast_head_dim, AttnDot::f32})
    SURE_IF_NEON({{"attention_bf16mmla__neonbf16", Isa::neon, Feature::arm_bf16},
                  detail::attention_task__neonbf16, bf16_dot_call, AttnDot::bf16})
    SURE_IF_NEON({{"attention_i8dot__neondot", Isa::neon, Feature::arm_dotprod}, detail::attention_task__neondot,
                  q8_dot_call, AttnDot::i8})
    SURE_IF_NEON({{"attention_flash__neon", Isa::neon}, detail::attention_task__neon, fast_head_dim, AttnDot::f32})
    {{"attention__scalar", Isa::scalar}, nullptr, any_call, AttnDot::f32},
};
// clang-format on

}  // namespace

std::span<const AttentionVariant> attention_variants() {
  return kVariants;
}

void attention(const AttentionArgs& a, int threads) {
  ScopedOp timed(Op::attention);
  if (a.nq <= 0 || a.heads <= 0) return;
  check_args(a);
  int64_t nk = 0;
  for (int i = 0; i < a.nseg; ++i) nk += a.segments[i].tokens;
  count_flops(4.0 * double(a.nq) * double(nk) * a.head_dim * a.heads);
  const AttentionVariant* v =
      select_variant(attention_variants(), [&](const AttentionVariant& c) { return c.accepts(a); });
  if (!v->task) return attention_reference(a);
  const detail::AttentionTaskFn fn = v->task;
  std::vector<int64_t> key_start(a.nseg + 1, 0);
  for (int s = 0; s < a.nseg; ++s) key_start[s + 1] = key_start[s] + a.segments[s].tokens;
  // Query ranges per head: as few as fit kMaxQueriesPerTask, but enough tasks for every thread twice; sizes
  // rounded to 32 queries (whole query groups). A query's result does not depend on the split.
  const int64_t min_blocks =
      std::max<int64_t>((a.nq + detail::kMaxQueriesPerTask - 1) / detail::kMaxQueriesPerTask,
                        (2 * threads + a.heads - 1) / a.heads);
  const int64_t qpt =
      std::min<int64_t>(detail::kMaxQueriesPerTask, ((a.nq + min_blocks - 1) / min_blocks + 31) / 32 * 32);
  const int64_t qblocks = (a.nq + qpt - 1) / qpt;
  parallel_for(a.heads * qblocks, threads, [&](int64_t task) {
    const int h = static_cast<int>(task / qblocks);
    const int64_t q0 = (task % qblocks) * qpt;
    const int64_t q1 = std::min(a.nq, q0 + qpt);
    fn(a, key_start.data(), h, q0, q1);
  });
}

}  // namespace sure::kernels
