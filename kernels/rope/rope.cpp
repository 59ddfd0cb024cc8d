#include "kernels/rope/rope.h"

#include <cstdio>
#include <cstdlib>

#include "kernels/check.h"
#include "kernels/profile/profile.h"
#include "kernels/rope/rope_kernels.h"

namespace sure::kernels {
namespace {

void require_multiple(const char* what, int head_dim, int multiple) {
  if (head_dim > 0 && head_dim % multiple == 0) return;
  precondition_failed("rope", std::string(what) + " needs a positive head_dim divisible by " +
                                  std::to_string(multiple) + " (got " + std::to_string(head_dim) + ")");
}

void run(RopeTokenFn fn, float* x, int64_t tokens, int heads, int head_dim, int64_t ld_token,
         const float* cos, const float* sin) {
  const int64_t half = head_dim / 2;
  for (int64_t t = 0; t < tokens; ++t) fn(x + t * ld_token, heads, head_dim, cos + t * half, sin + t * half);
}

// clang-format off
constexpr FnVariant<RopeTokenFn> kRotateHalf2d[] = {
    SURE_IF_AVX512({{"f32_rope_rotate_half_2d__avx512", Isa::avx512}, detail::rope_rotate_half_2d_token__avx512})
    SURE_IF_AVX2({{"f32_rope_rotate_half_2d__avx2", Isa::avx2}, detail::rope_rotate_half_2d_token__avx2})
    SURE_IF_NEON({{"f32_rope_rotate_half_2d__neon", Isa::neon}, detail::rope_rotate_half_2d_token__neon})
    {{"f32_rope_rotate_half_2d__scalar", Isa::scalar}, detail::rope_rotate_half_2d_token__ref},
};
// clang-format on

// clang-format off
constexpr FnVariant<RopeTokenFn> kInterleaved[] = {
    SURE_IF_AVX512({{"f32_rope_interleaved__avx512", Isa::avx512}, detail::rope_interleaved_token__avx512})
    SURE_IF_AVX2({{"f32_rope_interleaved__avx2", Isa::avx2}, detail::rope_interleaved_token__avx2})
    SURE_IF_NEON({{"f32_rope_interleaved__neon", Isa::neon}, detail::rope_interleaved_token__neon})
    {{"f32_rope_interleaved__scalar", Isa::scalar}, detail::rope_interleaved_token__ref},
};
// clang-format on

}  // namespace

std::span<const FnVariant<RopeTokenFn>> rope_rotate_half_2d_variants() {
  return kRotateHalf2d;
}

std::span<const FnVariant<RopeTokenFn>> rope_interleaved_variants() {
  return kInterleaved;
}

void rope_rotate_half_2d(float* x, int64_t tokens, int heads, int head_dim, int64_t ld_token,
                         const float* cos, const float* sin) {
  ScopedOp timed(Op::rope);
  require_multiple("rope_rotate_half_2d", head_dim, 4);
  run(select_fn(rope_rotate_half_2d_variants()), x, tokens, heads, head_dim, ld_token, cos, sin);
}

void rope_interleaved(float* x, int64_t tokens, int heads, int head_dim, int64_t ld_token, const float* cos,
                      const float* sin) {
  ScopedOp timed(Op::rope);
  require_multiple("rope_interleaved", head_dim, 2);
  run(select_fn(rope_interleaved_variants()), x, tokens, heads, head_dim, ld_token, cos, sin);
}

}  // namespace sure::kernels
