#include "kernels/rope/rope.h"

#include <cstdio>
#include <cstdlib>

#include "kernels/cpu.h"
#include "kernels/profile/profile.h"
#include "kernels/rope/rope_kernels.h"

namespace sure::kernels {
namespace {

void require_multiple(const char* what, int head_dim, int multiple) {
  if (head_dim > 0 && head_dim % multiple == 0) return;
  std::fprintf(stderr, "sure::kernels: %s needs a positive head_dim divisible by %d (got %d)\n", what,
               multiple, head_dim);
  std::abort();
}

void run(detail::RopeTokenFn fn, float* x, int64_t tokens, int heads, int head_dim, int64_t ld_token,
         const float* cos, const float* sin) {
  const int64_t half = head_dim / 2;
  for (int64_t t = 0; t < tokens; ++t) fn(x + t * ld_token, heads, head_dim, cos + t * half, sin + t * half);
}

}  // namespace

void rope_rotate_half_2d(float* x, int64_t tokens, int heads, int head_dim, int64_t ld_token,
                         const float* cos, const float* sin) {
  ScopedOp timed(Op::rope);
  require_multiple("rope_rotate_half_2d", head_dim, 4);
  detail::RopeTokenFn fn = detail::rope_rotate_half_2d_token__ref;
  switch (active_isa()) {
#if defined(SURE_KERNELS_AVX512)
    case Isa::avx512:
      fn = detail::rope_rotate_half_2d_token__avx512;
      break;
#endif
#if defined(SURE_KERNELS_AVX2)
    case Isa::avx2:
      fn = detail::rope_rotate_half_2d_token__avx2;
      break;
#endif
    default:
      break;
  }
  run(fn, x, tokens, heads, head_dim, ld_token, cos, sin);
}

void rope_interleaved(float* x, int64_t tokens, int heads, int head_dim, int64_t ld_token, const float* cos,
                      const float* sin) {
  ScopedOp timed(Op::rope);
  require_multiple("rope_interleaved", head_dim, 2);
  detail::RopeTokenFn fn = detail::rope_interleaved_token__ref;
  switch (active_isa()) {
#if defined(SURE_KERNELS_AVX512)
    case Isa::avx512:
      fn = detail::rope_interleaved_token__avx512;
      break;
#endif
#if defined(SURE_KERNELS_AVX2)
    case Isa::avx2:
      fn = detail::rope_interleaved_token__avx2;
      break;
#endif
    default:
      break;
  }
  run(fn, x, tokens, heads, head_dim, ld_token, cos, sin);
}

}  // namespace sure::kernels
