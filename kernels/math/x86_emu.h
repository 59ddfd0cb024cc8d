// Shims for the AVX-512 / AVX-VNNI intrinsics that SIMDe 0.7 lacks, or implements with other results than
// the instruction, under emulation (kernels/math/x86_simd.h includes this after SIMDe, with
// SIMDE_ENABLE_NATIVE_ALIASES). Each is the instruction's documented result, lane by lane in plain C++
// (vectorised by the compiler), so it builds at any x86-64 level; each macro replaces the intrinsic's name.
// tests/kernels/test_x86_emu.cpp compares every shim with the real instruction where the CPU has it and with
// a scalar model of the instruction everywhere.
//
// Masked loads and stores touch only the lanes of the mask, as the instructions do (fault suppression): a
// tail load at the end of a buffer reads nothing past it.
#pragma once

#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>

namespace sure::kernels::x86emu {

template <class T, class V>
[[gnu::always_inline]] inline void to_lanes(V v, T* out) {
  static_assert(sizeof(V) % sizeof(T) == 0);
  std::memcpy(out, &v, sizeof(V));
}
template <class V, class T>
[[gnu::always_inline]] inline V from_lanes(const T* in) {
  V v;
  std::memcpy(&v, in, sizeof(V));
  return v;
}

// fp32 -> bf16 of vcvtne(2)ps2bf16: round to nearest even, NaN kept (quieted), denormal inputs as signed
// zeros (DAZ, whatever MXCSR says; kernels/gemm/gemm.h's f32_to_bf16 rounds them instead).
[[gnu::always_inline]] inline uint16_t cvtne_bf16(float f) {
  uint32_t u;
  std::memcpy(&u, &f, 4);
  if ((u & 0x7fffffffu) > 0x7f800000u) return static_cast<uint16_t>((u >> 16) | 0x40u);
  if ((u & 0x7f800000u) == 0) u &= 0x80000000u;
  return static_cast<uint16_t>((u + 0x7fffu + ((u >> 16) & 1u)) >> 16);
}

// 16 floats: bf16 of b in the low 16 words, of a in the high 16.
[[gnu::always_inline]] inline simde__m512bh mm512_cvtne2ps_pbh(simde__m512 a, simde__m512 b) {
  float fa[16], fb[16];
  uint16_t r[32];
  to_lanes(a, fa);
  to_lanes(b, fb);
  for (int i = 0; i < 16; ++i) r[i] = cvtne_bf16(fb[i]), r[16 + i] = cvtne_bf16(fa[i]);
  return from_lanes<simde__m512bh>(r);
}

[[gnu::always_inline]] inline simde__m256bh mm512_cvtneps_pbh(simde__m512 a) {
  float fa[16];
  uint16_t r[16];
  to_lanes(a, fa);
  for (int i = 0; i < 16; ++i) r[i] = cvtne_bf16(fa[i]);
  return from_lanes<simde__m256bh>(r);
}

[[gnu::always_inline]] inline simde__m512 mm512_mask_loadu_ps(simde__m512 src, simde__mmask16 k,
                                                              const void* p) {
  float r[16];
  to_lanes(src, r);
  const float* f = static_cast<const float*>(p);
  for (int i = 0; i < 16; ++i)
    if (k >> i & 1) std::memcpy(&r[i], f + i, 4);
  return from_lanes<simde__m512>(r);
}

[[gnu::always_inline]] inline simde__m512 mm512_maskz_loadu_ps(simde__mmask16 k, const void* p) {
  float r[16] = {};
  const float* f = static_cast<const float*>(p);
  for (int i = 0; i < 16; ++i)
    if (k >> i & 1) std::memcpy(&r[i], f + i, 4);
  return from_lanes<simde__m512>(r);
}

[[gnu::always_inline]] inline void mm512_mask_storeu_ps(void* p, simde__mmask16 k, simde__m512 v) {
  float r[16];
  to_lanes(v, r);
  float* f = static_cast<float*>(p);
  for (int i = 0; i < 16; ++i)
    if (k >> i & 1) std::memcpy(f + i, &r[i], 4);
}

// Within each 128-bit lane, element i takes element (imm >> 2i) & 3.
[[gnu::always_inline]] inline simde__m512 mm512_permute_ps(simde__m512 v, int imm) {
  float a[16], r[16];
  to_lanes(v, a);
  for (int i = 0; i < 16; ++i) r[i] = a[(i & ~3) + ((imm >> (2 * (i & 3))) & 3)];
  return from_lanes<simde__m512>(r);
}

[[gnu::always_inline]] inline simde__m256 mm512_extractf32x8_ps(simde__m512 v, int imm) {
  float a[16];
  to_lanes(v, a);
  return from_lanes<simde__m256>(a + 8 * (imm & 1));
}

// Even lanes a·b − c, odd lanes a·b + c, fused (one rounding).
[[gnu::always_inline]] inline simde__m512 mm512_fmaddsub_ps(simde__m512 a, simde__m512 b, simde__m512 c) {
  float x[16], y[16], z[16], r[16];
  to_lanes(a, x);
  to_lanes(b, y);
  to_lanes(c, z);
  for (int i = 0; i < 16; ++i) r[i] = std::fma(x[i], y[i], i & 1 ? z[i] : -z[i]);
  return from_lanes<simde__m512>(r);
}

[[gnu::always_inline]] inline simde__m512i mm512_cvtepu16_epi32(simde__m256i v) {
  uint16_t a[16];
  uint32_t r[16];
  to_lanes(v, a);
  for (int i = 0; i < 16; ++i) r[i] = a[i];
  return from_lanes<simde__m512i>(r);
}

// vcvtdq2ps and vcvtps2dq at MXCSR's defaults (round to nearest even); a float out of the int32 range or NaN
// gives 0x80000000, the integer indefinite.
[[gnu::always_inline]] inline simde__m512 mm512_cvtepi32_ps(simde__m512i v) {
  int32_t a[16];
  float r[16];
  to_lanes(v, a);
  for (int i = 0; i < 16; ++i) r[i] = static_cast<float>(a[i]);
  return from_lanes<simde__m512>(r);
}
[[gnu::always_inline]] inline simde__m512i mm512_cvtps_epi32(simde__m512 v) {
  float a[16];
  int32_t r[16];
  to_lanes(v, a);
  for (int i = 0; i < 16; ++i)
    r[i] = a[i] >= -2147483648.0f && a[i] < 2147483648.0f ? static_cast<int32_t>(std::nearbyint(a[i]))
                                                          : std::numeric_limits<int32_t>::min();
  return from_lanes<simde__m512i>(r);
}

// vscalefps at MXCSR's defaults: a·2^floor(b) rounded once (subnormal results and overflow as one
// multiplication would give them). SIMDe 0.7 multiplies by exp2(floor(b)), which is 0 or inf outside the
// float range of 2^n, where the instruction's result is not.
[[gnu::always_inline]] inline float scalef(float a, float b) {
  if (std::isnan(a)) return a + a;  // quieted
  if (std::isnan(b)) return b + b;
  if (std::isinf(b)) {
    if (b > 0) return a == 0 ? std::numeric_limits<float>::quiet_NaN() : a * b;
    return std::isinf(a) ? std::numeric_limits<float>::quiet_NaN() : std::copysign(0.0f, a);
  }
  const float n = std::floor(b);
  const int e = n > 1000 ? 1000 : n < -1000 ? -1000 : static_cast<int>(n);
  return std::ldexp(a, e);
}

[[gnu::always_inline]] inline simde__m512 mm512_scalef_ps(simde__m512 a, simde__m512 b) {
  float x[16], y[16], r[16];
  to_lanes(a, x);
  to_lanes(b, y);
  for (int i = 0; i < 16; ++i) r[i] = scalef(x[i], y[i]);
  return from_lanes<simde__m512>(r);
}

// vdpbf16ps: per fp32 lane, acc += a.odd·b.odd, then acc += a.even·b.even (the products of two bf16 are
// exact in fp32; each addition rounds to nearest even). Denormal inputs and results are zero (DAZ, FTZ),
// whatever MXCSR says.
[[gnu::always_inline]] inline float daz(float f) {
  return std::fpclassify(f) == FP_SUBNORMAL ? std::copysign(0.0f, f) : f;
}
[[gnu::always_inline]] inline float bf16_value(uint16_t h) {
  const uint32_t u = uint32_t(h) << 16;
  float f;
  std::memcpy(&f, &u, 4);
  return daz(f);
}
template <int N, class VF, class VB>
[[gnu::always_inline]] inline VF dpbf16(VF acc, VB a, VB b) {
  float c[N];
  uint16_t x[2 * N], y[2 * N];
  to_lanes(acc, c);
  to_lanes(a, x);
  to_lanes(b, y);
  for (int i = 0; i < N; ++i) {
    float s = daz(c[i]);
    s = daz(s + bf16_value(x[2 * i + 1]) * bf16_value(y[2 * i + 1]));
    s = daz(s + bf16_value(x[2 * i]) * bf16_value(y[2 * i]));
    c[i] = s;
  }
  return from_lanes<VF>(c);
}

// vpdpbusd: per int32 lane, acc + Σ_{j<4} u8(a.byte[4i+j])·s8(b.byte[4i+j]), wrapping.
template <int N, class V>
[[gnu::always_inline]] inline V dpbusd(V acc, V a, V b) {
  int32_t c[N];
  uint8_t x[4 * N];
  int8_t y[4 * N];
  to_lanes(acc, c);
  to_lanes(a, x);
  to_lanes(b, y);
  for (int i = 0; i < N; ++i) {
    int32_t s = 0;
    for (int j = 0; j < 4; ++j) s += int32_t(x[4 * i + j]) * int32_t(y[4 * i + j]);
    c[i] = static_cast<int32_t>(static_cast<uint32_t>(c[i]) + static_cast<uint32_t>(s));
  }
  return from_lanes<V>(c);
}

}  // namespace sure::kernels::x86emu

#undef _mm512_cvtne2ps_pbh
#define _mm512_cvtne2ps_pbh(a, b) ::sure::kernels::x86emu::mm512_cvtne2ps_pbh(a, b)
#undef _mm512_cvtneps_pbh
#define _mm512_cvtneps_pbh(a) ::sure::kernels::x86emu::mm512_cvtneps_pbh(a)
#undef _mm512_mask_loadu_ps
#define _mm512_mask_loadu_ps(src, k, p) ::sure::kernels::x86emu::mm512_mask_loadu_ps(src, k, p)
#undef _mm512_maskz_loadu_ps
#define _mm512_maskz_loadu_ps(k, p) ::sure::kernels::x86emu::mm512_maskz_loadu_ps(k, p)
#undef _mm512_mask_storeu_ps
#define _mm512_mask_storeu_ps(p, k, v) ::sure::kernels::x86emu::mm512_mask_storeu_ps(p, k, v)
#undef _mm512_permute_ps
#define _mm512_permute_ps(v, imm) ::sure::kernels::x86emu::mm512_permute_ps(v, imm)
#undef _mm512_extractf32x8_ps
#define _mm512_extractf32x8_ps(v, imm) ::sure::kernels::x86emu::mm512_extractf32x8_ps(v, imm)
#undef _mm512_fmaddsub_ps
#define _mm512_fmaddsub_ps(a, b, c) ::sure::kernels::x86emu::mm512_fmaddsub_ps(a, b, c)
#undef _mm512_cvtepu16_epi32
#define _mm512_cvtepu16_epi32(v) ::sure::kernels::x86emu::mm512_cvtepu16_epi32(v)
#undef _mm512_shuffle_f32x4  // SIMDe's own form, which it does not alias
#define _mm512_shuffle_f32x4(a, b, imm) simde_mm512_shuffle_f32x4(a, b, imm)
#undef _mm512_cvtepi32_ps
#define _mm512_cvtepi32_ps(v) ::sure::kernels::x86emu::mm512_cvtepi32_ps(v)
#undef _mm512_cvtps_epi32
#define _mm512_cvtps_epi32(v) ::sure::kernels::x86emu::mm512_cvtps_epi32(v)
#undef _mm512_undefined_ps
#define _mm512_undefined_ps() _mm512_setzero_ps()
#undef _mm512_scalef_ps
#define _mm512_scalef_ps(a, b) ::sure::kernels::x86emu::mm512_scalef_ps(a, b)
#undef _mm512_dpbf16_ps
#define _mm512_dpbf16_ps(acc, a, b) ::sure::kernels::x86emu::dpbf16<16, simde__m512>(acc, a, b)
#undef _mm512_dpbusd_epi32
#define _mm512_dpbusd_epi32(acc, a, b) ::sure::kernels::x86emu::dpbusd<16, simde__m512i>(acc, a, b)
#undef _mm256_dpbusd_avx_epi32
#define _mm256_dpbusd_avx_epi32(acc, a, b) ::sure::kernels::x86emu::dpbusd<8, simde__m256i>(acc, a, b)
