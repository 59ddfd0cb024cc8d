// The emulation shims of kernels/math/x86_emu.h (the AVX-512 / VNNI intrinsics that SIMDe 0.7 lacks or
// implements with other results, used by the kernels of a SURE_AVX512_EMU build) against the real
// instructions where this CPU has them, bit for bit, and against a scalar statement of each instruction (or
// the project's own reference, f32_to_bf16) everywhere. Built wherever SIMDe's headers are installed.
//
// This file includes x86_simd.h in its emulated form: an intrinsic's name is the shim (or SIMDe's form),
// and the name in parentheses, (_mm512_...)(...), is GCC's own intrinsic, the real instruction, called only
// from the SURE_REAL functions below (compiled for AVX-512) when the CPU has it. Vectors cross between the
// two only through memory (a vector argument of a function with other target flags changes the ABI).
// Optimised builds only: without optimisation GCC defines the immediate-operand intrinsics as macros, which
// have no name in parentheses. Not in the sanitizer build (.ci/sanitize): there GCC 12 miscompiles this
// file's lane checks under -fsanitize=undefined at -O2 (equal lanes compared unequal in the vshuff32x4 case).
#include <doctest/doctest.h>

#if defined(__x86_64__) && defined(__OPTIMIZE__) && !defined(__SANITIZE_ADDRESS__) && \
    __has_include(<simde/x86/avx512.h>)

#include <immintrin.h>  // GCC's intrinsics first, so that their names in parentheses stay the real ones

// GCC 12 false positives inside its own AVX-512 intrinsics (_mm512_undefined_*), as in
// kernels/CMakeLists.txt.
#pragma GCC diagnostic ignored "-Wuninitialized"
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#include <sys/mman.h>
#include <unistd.h>

#include <array>
#include <bit>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <limits>
#include <random>
#include <vector>

#define SURE_X86_EMU 1
#include "kernels/cpu.h"
#include "kernels/gemm/gemm.h"
#include "kernels/math/x86_simd.h"

namespace {

using u32 = uint32_t;

#define SURE_REAL \
  __attribute__((target("avx2,fma,f16c,avx512f,avx512bw,avx512dq,avx512vl,avx512bf16,avx512vnni"), noinline))
#define SURE_REAL_AVXVNNI __attribute__((target("avx2,fma,avxvnni"), noinline))

bool real_avx512() {
  return sure::kernels::host_cpu_features().avx512;
}
bool real_bf16() {
  return real_avx512() && __builtin_cpu_supports("avx512bf16");
}
bool real_vnni512() {
  return real_avx512() && __builtin_cpu_supports("avx512vnni");
}
bool real_avxvnni() {
  return sure::kernels::host_cpu_features().avx2_fma && __builtin_cpu_supports("avxvnni");
}

void report_real(const char* what, bool real) {
  if (!real)
    std::printf("SKIP: %s: this CPU lacks the real instruction, shims checked against the model only\n",
                what);
}

u32 bits(float f) {
  return std::bit_cast<u32>(f);
}
float from_bits(u32 u) {
  return std::bit_cast<float>(u);
}
// Equal bits, or both NaN (NaN payloads are compared where the results are integers: the bf16 conversions).
bool same(float a, float b) {
  return bits(a) == bits(b) || (std::isnan(a) && std::isnan(b));
}

// Random floats with the special values first: zeros, denormals, the smallest normals, bf16 rounding ties,
// infinities, quiet and signalling NaNs with payloads, the largest finite values.
std::vector<float> test_floats(size_t n, uint32_t seed) {
  std::vector<float> v;
  for (u32 u : {0x00000000u, 0x80000000u, 0x00000001u, 0x807fffffu, 0x00400000u, 0x00800000u,
                0x80800000u, 0x3f808000u, 0x3f818000u, 0x3f80ffffu, 0x3f7f8000u, 0x7f800000u,
                0xff800000u, 0x7fc00000u, 0xffc00001u, 0x7f800001u, 0x7fa5a5a5u, 0xff812345u,
                0x7f7fffffu, 0xff7fffffu, 0x7f7f8000u, 0x3f800000u, 0xbf800000u})
    v.push_back(from_bits(u));
  std::mt19937 rng(seed);
  std::normal_distribution<float> normal(0.f, 3.f);
  while (v.size() < n) v.push_back(v.size() % 2 ? from_bits(u32(rng())) : normal(rng));
  return v;
}

float daz(float f) {
  return std::fpclassify(f) == FP_SUBNORMAL ? std::copysign(0.f, f) : f;
}

// ---- the real instructions, memory in, memory out ----
SURE_REAL void real_cvtne2ps_pbh(const float* a, const float* b, uint16_t* out) {
  const __m512bh r = (_mm512_cvtne2ps_pbh)((_mm512_loadu_ps)(a), (_mm512_loadu_ps)(b));
  std::memcpy(out, &r, 64);
}
SURE_REAL void real_cvtneps_pbh(const float* a, uint16_t* out) {
  const __m256bh r = (_mm512_cvtneps_pbh)((_mm512_loadu_ps)(a));
  std::memcpy(out, &r, 32);
}
SURE_REAL void real_mask_loadu(const float* src, uint16_t k, const float* p, float* out) {
  (_mm512_storeu_ps)(out, (_mm512_mask_loadu_ps)((_mm512_loadu_ps)(src), k, p));
}
SURE_REAL void real_maskz_loadu(uint16_t k, const float* p, float* out) {
  (_mm512_storeu_ps)(out, (_mm512_maskz_loadu_ps)(k, p));
}
SURE_REAL void real_mask_storeu(float* p, uint16_t k, const float* v) {
  (_mm512_mask_storeu_ps)(p, k, (_mm512_loadu_ps)(v));
}
template <int Imm>
SURE_REAL void real_permute(const float* v, float* out) {
  (_mm512_storeu_ps)(out, (_mm512_permute_ps)((_mm512_loadu_ps)(v), Imm));
}
template <int Imm>
SURE_REAL void real_shuffle_f32x4(const float* a, const float* b, float* out) {
  (_mm512_storeu_ps)(out, (_mm512_shuffle_f32x4)((_mm512_loadu_ps)(a), (_mm512_loadu_ps)(b), Imm));
}
SURE_REAL void real_extract(const float* v, float* lo, float* hi) {
  const __m512 x = (_mm512_loadu_ps)(v);
  (_mm256_storeu_ps)(lo, (_mm512_extractf32x8_ps)(x, 0));
  (_mm256_storeu_ps)(hi, (_mm512_extractf32x8_ps)(x, 1));
}
SURE_REAL void real_fmaddsub(const float* a, const float* b, const float* c, float* out) {
  (_mm512_storeu_ps)(out,
                     (_mm512_fmaddsub_ps)((_mm512_loadu_ps)(a), (_mm512_loadu_ps)(b), (_mm512_loadu_ps)(c)));
}
SURE_REAL void real_cvtepu16(const uint16_t* v, u32* out) {
  (_mm512_storeu_si512)(out,
                        (_mm512_cvtepu16_epi32)((_mm256_loadu_si256)(reinterpret_cast<const __m256i_u*>(v))));
}
SURE_REAL void real_scalef(const float* a, const float* b, float* out) {
  (_mm512_storeu_ps)(out, (_mm512_scalef_ps)((_mm512_loadu_ps)(a), (_mm512_loadu_ps)(b)));
}
SURE_REAL void real_cvt(const float* a, const int32_t* b, int32_t* to_int, float* to_float) {
  (_mm512_storeu_si512)(to_int, (_mm512_cvtps_epi32)((_mm512_loadu_ps)(a)));
  (_mm512_storeu_ps)(to_float, (_mm512_cvtepi32_ps)((_mm512_loadu_si512)(b)));
}
SURE_REAL void real_roundscale(const float* a, float* out) {
  (_mm512_storeu_ps)(
      out, (_mm512_roundscale_ps)((_mm512_loadu_ps)(a), _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC));
}
SURE_REAL void real_dpbf16(const float* acc, const u32* a, const u32* b, float* out) {
  const __m512bh x = (__m512bh)(_mm512_loadu_si512)(a), y = (__m512bh)(_mm512_loadu_si512)(b);
  (_mm512_storeu_ps)(out, (_mm512_dpbf16_ps)((_mm512_loadu_ps)(acc), x, y));
}
SURE_REAL void real_dpbusd512(const int32_t* acc, const u32* a, const u32* b, int32_t* out) {
  (_mm512_storeu_si512)(out, (_mm512_dpbusd_epi32)((_mm512_loadu_si512)(acc), (_mm512_loadu_si512)(a),
                                                   (_mm512_loadu_si512)(b)));
}
SURE_REAL_AVXVNNI void real_dpbusd256(const int32_t* acc, const u32* a, const u32* b, int32_t* out) {
  // GCC's own __m256i_u: in this file __m256i may be SIMDe's type (no AVX2 flags)
  const auto* c = reinterpret_cast<const __m256i_u*>(acc);
  const auto *x = reinterpret_cast<const __m256i_u*>(a), *y = reinterpret_cast<const __m256i_u*>(b);
  (_mm256_storeu_si256)(
      reinterpret_cast<__m256i_u*>(out),
      (_mm256_dpbusd_avx_epi32)((_mm256_loadu_si256)(c), (_mm256_loadu_si256)(x), (_mm256_loadu_si256)(y)));
}

// ---- the shims (and SIMDe), memory in, memory out ----
__m512 ld(const float* p) {
  return _mm512_loadu_ps(p);
}
void st(float* p, __m512 v) {
  _mm512_storeu_ps(p, v);
}

// A page whose next page is unmapped: a masked access of lanes >= n at end(n) would fault.
struct GuardedPage {
  size_t page = size_t(sysconf(_SC_PAGESIZE));
  char* base =
      static_cast<char*>(mmap(nullptr, 2 * page, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0));
  GuardedPage() {
    REQUIRE(base != MAP_FAILED);
    REQUIRE(mprotect(base + page, page, PROT_NONE) == 0);
  }
  ~GuardedPage() { munmap(base, 2 * page); }
  float* end(int n) { return reinterpret_cast<float*>(base + page) - n; }  // n floats before the guard
};

}  // namespace

TEST_CASE("x86 emulation: bf16 conversions (vcvtne2ps2bf16, vcvtneps2bf16) bit for bit") {
  const bool real = real_bf16();
  report_real("vcvtne2ps2bf16", real);
  const auto v = test_floats(16 * 512, 1);
  for (size_t i = 0; i + 32 <= v.size(); i += 32) {
    const float *a = &v[i], *b = &v[i + 16];
    uint16_t emu2[32], emu1[16];
    const __m512bh r2 = _mm512_cvtne2ps_pbh(ld(a), ld(b));
    const __m256bh r1 = _mm512_cvtneps_pbh(ld(a));
    std::memcpy(emu2, &r2, 64);
    std::memcpy(emu1, &r1, 32);
    for (int j = 0; j < 16; ++j) {
      CAPTURE(bits(a[j]));
      CAPTURE(bits(b[j]));
      // The model: the project's scalar conversion (NaN payloads kept, quieted) of the input with
      // denormals as signed zeros (the instruction's DAZ).
      const auto model = [](float x) { return sure::kernels::f32_to_bf16(daz(x)); };
      REQUIRE(emu2[j] == model(b[j]));
      REQUIRE(emu2[16 + j] == model(a[j]));
      REQUIRE(emu1[j] == model(a[j]));
    }
    if (real) {
      uint16_t hw2[32], hw1[16];
      real_cvtne2ps_pbh(a, b, hw2);
      real_cvtneps_pbh(a, hw1);
      for (int j = 0; j < 32; ++j) REQUIRE(emu2[j] == hw2[j]);
      for (int j = 0; j < 16; ++j) REQUIRE(emu1[j] == hw1[j]);
    }
  }
}

TEST_CASE("x86 emulation: masked loads and stores touch only the mask's lanes") {
  const bool real = real_avx512();
  report_real("masked vmovups", real);
  const auto src = test_floats(16, 2), mem = test_floats(64, 3);
  GuardedPage g;
  for (int n = 0; n < 16; ++n) {  // tail masks at the end of a page: lanes >= n lie on the unmapped page
    CAPTURE(n);
    const uint16_t k = uint16_t((1u << n) - 1);
    float* p = g.end(n);
    std::memcpy(p, mem.data(), sizeof(float) * size_t(n));
    float a[16], z[16];
    st(a, _mm512_mask_loadu_ps(ld(src.data()), k, p));
    st(z, _mm512_maskz_loadu_ps(k, p));
    for (int i = 0; i < 16; ++i) {
      REQUIRE(same(a[i], i < n ? mem[i] : src[i]));
      REQUIRE(same(z[i], i < n ? mem[i] : 0.0f));
      REQUIRE((i < n || bits(z[i]) == 0));
    }
    _mm512_mask_storeu_ps(p, k, ld(src.data()));
    for (int i = 0; i < n; ++i) REQUIRE(same(p[i], src[i]));
    if (real) {
      float ra[16], rz[16];
      real_mask_loadu(src.data(), k, p, ra);
      real_maskz_loadu(k, p, rz);
      real_mask_storeu(p, k, mem.data());
      for (int i = 0; i < 16; ++i) REQUIRE((bits(ra[i]) == bits(a[i]) && bits(rz[i]) == bits(z[i])));
    }
  }
  std::mt19937 rng(4);
  for (int t = 0; t < 4096; ++t) {  // any mask, in mapped memory
    const uint16_t k = t < 16 ? uint16_t(0xffffu << t) : uint16_t(rng());
    CAPTURE(k);
    float a[16], z[16], s[16], ra[16], rz[16], rs[16];
    st(a, _mm512_mask_loadu_ps(ld(src.data()), k, mem.data() + 7));
    st(z, _mm512_maskz_loadu_ps(k, mem.data() + 7));
    std::memcpy(s, mem.data() + 20, sizeof s);
    _mm512_mask_storeu_ps(s, k, ld(src.data()));
    for (int i = 0; i < 16; ++i) {
      const bool on = k >> i & 1;
      REQUIRE(bits(a[i]) == bits(on ? mem[7 + i] : src[i]));
      REQUIRE(bits(z[i]) == (on ? bits(mem[7 + i]) : 0u));
      REQUIRE(bits(s[i]) == bits(on ? src[i] : mem[20 + i]));
    }
    if (real) {
      real_mask_loadu(src.data(), k, mem.data() + 7, ra);
      real_maskz_loadu(k, mem.data() + 7, rz);
      std::memcpy(rs, mem.data() + 20, sizeof rs);
      real_mask_storeu(rs, k, src.data());
      for (int i = 0; i < 16; ++i)
        REQUIRE((bits(ra[i]) == bits(a[i]) && bits(rz[i]) == bits(z[i]) && bits(rs[i]) == bits(s[i])));
    }
  }
}

template <int Imm>
void check_permute(const float* v, bool real) {
  CAPTURE(Imm);
  float e[16], r[16];
  st(e, _mm512_permute_ps(ld(v), Imm));
  for (int i = 0; i < 16; ++i) REQUIRE(bits(e[i]) == bits(v[4 * (i / 4) + ((Imm >> (2 * (i % 4))) & 3)]));
  if (real) {
    real_permute<Imm>(v, r);
    for (int i = 0; i < 16; ++i) REQUIRE(bits(e[i]) == bits(r[i]));
  }
}

template <int Imm>
void check_shuffle_f32x4(const float* a, const float* b, bool real) {
  CAPTURE(Imm);
  float e[16], r[16];
  st(e, _mm512_shuffle_f32x4(ld(a), ld(b), Imm));
  for (int i = 0; i < 16; ++i) {  // 128-bit blocks 0, 1 from a, 2, 3 from b, each chosen by 2 bits of Imm
    const int blk = i / 4, sel = (Imm >> (2 * blk)) & 3;
    REQUIRE(bits(e[i]) == bits((blk < 2 ? a : b)[4 * sel + i % 4]));
  }
  if (real) {
    real_shuffle_f32x4<Imm>(a, b, r);
    for (int i = 0; i < 16; ++i) REQUIRE(bits(e[i]) == bits(r[i]));
  }
}

TEST_CASE("x86 emulation: vpermilps, vshuff32x4, vextractf32x8, vpmovzxwd") {
  const bool real = real_avx512();
  report_real("vpermilps / vshuff32x4 / vextractf32x8 / vpmovzxwd", real);
  const auto v = test_floats(16, 5);
  check_permute<0xB1>(v.data(), real);  // the kernels' one immediate (swap_pairs)
  check_permute<0x00>(v.data(), real);
  check_permute<0x1B>(v.data(), real);
  check_permute<0x4E>(v.data(), real);
  check_permute<0xE4>(v.data(), real);
  check_permute<0x39>(v.data(), real);
  check_permute<0xD8>(v.data(), real);
  const auto w = test_floats(16, 14);
  check_shuffle_f32x4<0x44>(v.data(), w.data(), real);  // the immediates of the GEMM packers' transpose
  check_shuffle_f32x4<0xEE>(v.data(), w.data(), real);
  check_shuffle_f32x4<0x88>(v.data(), w.data(), real);
  check_shuffle_f32x4<0xDD>(v.data(), w.data(), real);
  check_shuffle_f32x4<0x1B>(v.data(), w.data(), real);
  float lo[8], hi[8], rlo[8], rhi[8];
  _mm256_storeu_ps(lo, _mm512_extractf32x8_ps(ld(v.data()), 0));
  _mm256_storeu_ps(hi, _mm512_extractf32x8_ps(ld(v.data()), 1));
  for (int i = 0; i < 8; ++i) REQUIRE((bits(lo[i]) == bits(v[i]) && bits(hi[i]) == bits(v[8 + i])));
  if (real) {
    real_extract(v.data(), rlo, rhi);
    for (int i = 0; i < 8; ++i) REQUIRE((bits(lo[i]) == bits(rlo[i]) && bits(hi[i]) == bits(rhi[i])));
  }
  std::mt19937 rng(6);
  for (int t = 0; t < 64; ++t) {
    uint16_t w[16];
    u32 e[16], r[16];
    for (auto& x : w) x = uint16_t(rng());
    if (t == 0) w[3] = 0xffff, w[4] = 0x8000;
    _mm512_storeu_si512(e, _mm512_cvtepu16_epi32(_mm256_loadu_si256(reinterpret_cast<const __m256i*>(w))));
    for (int i = 0; i < 16; ++i) REQUIRE(e[i] == w[i]);
    if (real) {
      real_cvtepu16(w, r);
      for (int i = 0; i < 16; ++i) REQUIRE(e[i] == r[i]);
    }
  }
}

TEST_CASE("x86 emulation: vfmaddsub, vscalefps and SIMDe's vrndscaleps bit for bit") {
  const bool real = real_avx512();
  report_real("vfmaddsub132ps / vscalefps / vrndscaleps", real);
  const auto a = test_floats(16 * 256, 7), b = test_floats(16 * 256, 8), c = test_floats(16 * 256, 9);
  std::mt19937 rng(10);
  std::vector<float> n(a.size());  // scalef exponents: integers and fractions over [-320, 320], specials
  for (size_t i = 0; i < n.size(); ++i)
    n[i] = i < 64 ? b[i] : i % 3 ? float(int(rng() % 641) - 320) : float(int(rng() % 6401) - 3200) / 10;
  int simde_scalef_differs = 0;
  for (size_t i = 0; i < a.size(); i += 16) {
    float e[16], r[16];
    st(e, _mm512_fmaddsub_ps(ld(&a[i]), ld(&b[i]), ld(&c[i])));
    for (int j = 0; j < 16; ++j)
      REQUIRE(same(e[j], std::fma(a[i + j], b[i + j], j % 2 ? c[i + j] : -c[i + j])));
    if (real) {
      real_fmaddsub(&a[i], &b[i], &c[i], r);
      for (int j = 0; j < 16; ++j) REQUIRE(same(e[j], r[j]));
    }
    st(e, _mm512_scalef_ps(ld(&a[i]), ld(&n[i])));
    for (int j = 0; j < 16; ++j) {
      const float x = a[i + j], y = n[i + j];
      if (std::isfinite(y) && !std::isnan(x))
        REQUIRE(same(e[j], std::ldexp(x, int(std::floor(std::fmax(-1000.f, std::fmin(1000.f, y)))))));
    }
    if (real) {
      real_scalef(&a[i], &n[i], r);
      float s[16];
      st(s, simde_mm512_scalef_ps(ld(&a[i]), ld(&n[i])));
      for (int j = 0; j < 16; ++j) simde_scalef_differs += !same(s[j], r[j]);
      for (int j = 0; j < 16; ++j) {
        CAPTURE(bits(a[i + j]));
        CAPTURE(n[i + j]);
        REQUIRE(same(e[j], r[j]));
      }
      st(e, _mm512_roundscale_ps(ld(&a[i]), _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC));
      real_roundscale(&a[i], r);
      for (int j = 0; j < 16; ++j) REQUIRE(same(e[j], r[j]));
    }
  }
  if (real)
    MESSAGE("SIMDe's own vscalefps differs from the instruction in " << simde_scalef_differs << " of "
                                                                     << a.size() << " lanes");
}

TEST_CASE("x86 emulation: vcvtps2dq and vcvtdq2ps bit for bit") {
  const bool real = real_avx512();
  report_real("vcvtps2dq / vcvtdq2ps", real);
  auto a = test_floats(16 * 256, 15);
  for (float x : {2147483520.f, 2147483648.f, -2147483648.f, -2147483904.f, 0.5f, 1.5f, 2.5f, -0.5f, -1.5f})
    a.push_back(x);
  while (a.size() % 16) a.push_back(0.f);
  std::mt19937 rng(16);
  for (size_t i = 0; i < a.size(); i += 16) {
    int32_t b[16], ei[16], ri[16];
    float ef[16], rf[16];
    for (auto& x : b) x = i == 0 ? INT32_MAX - int32_t(rng() % 256) : int32_t(rng());
    _mm512_storeu_si512(ei, _mm512_cvtps_epi32(ld(&a[i])));
    st(ef, _mm512_cvtepi32_ps(_mm512_loadu_si512(b)));
    for (int j = 0; j < 16; ++j) {
      const float x = a[i + j];
      const bool in = x >= -2147483648.f && x < 2147483648.f;  // false for NaN
      REQUIRE(ei[j] == (in ? int32_t(std::nearbyint(double(x))) : INT32_MIN));
      REQUIRE(bits(ef[j]) == bits(float(b[j])));
    }
    if (real) {
      real_cvt(&a[i], b, ri, rf);
      for (int j = 0; j < 16; ++j) {
        CAPTURE(bits(a[i + j]));
        REQUIRE(ei[j] == ri[j]);
        REQUIRE(bits(ef[j]) == bits(rf[j]));
      }
    }
  }
}

TEST_CASE("x86 emulation: vdpbf16ps bit for bit") {
  const bool real = real_bf16();
  report_real("vdpbf16ps", real);
  std::mt19937 rng(11);
  std::normal_distribution<float> normal(0.f, 1.f);
  const auto acc = test_floats(16 * 512, 12);
  int simde_differs = 0;
  for (size_t i = 0; i < acc.size(); i += 16) {
    u32 x[16], y[16];
    for (int j = 0; j < 16; ++j) {
      // bf16 pairs: normal values, and every 8th random bits (denormals, NaN, inf among them)
      const auto h = [&] { return rng() % 8 ? sure::kernels::f32_to_bf16(normal(rng)) : uint16_t(rng()); };
      x[j] = h() | u32(h()) << 16;
      y[j] = h() | u32(h()) << 16;
    }
    const __m512bh bx = (__m512bh)_mm512_loadu_si512(x), by = (__m512bh)_mm512_loadu_si512(y);
    float e[16], s[16], r[16];
    st(e, _mm512_dpbf16_ps(ld(&acc[i]), bx, by));
    st(s, simde_mm512_dpbf16_ps(ld(&acc[i]), bx, by));
    for (int j = 0; j < 16;
         ++j) {  // the model: odd pair first, each product exact, each sum rounded, DAZ/FTZ
      const auto f = [](uint16_t h) { return daz(std::bit_cast<float>(u32(h) << 16)); };
      float m = daz(acc[i + j]);
      m = daz(m + f(uint16_t(x[j] >> 16)) * f(uint16_t(y[j] >> 16)));
      m = daz(m + f(uint16_t(x[j])) * f(uint16_t(y[j])));
      REQUIRE(same(e[j], m));
    }
    if (real) {
      real_dpbf16(&acc[i], x, y, r);
      for (int j = 0; j < 16; ++j) {
        CAPTURE(bits(acc[i + j]));
        CAPTURE(x[j]);
        CAPTURE(y[j]);
        REQUIRE(same(e[j], r[j]));
        simde_differs += !same(s[j], r[j]);
      }
    }
  }
  if (real)
    MESSAGE("SIMDe's own vdpbf16ps differs from the instruction in " << simde_differs << " of " << acc.size()
                                                                     << " lanes");
}

TEST_CASE("x86 emulation: vpdpbusd (AVX512-VNNI zmm, AVX-VNNI ymm) exact") {
  const bool real512 = real_vnni512(), real256 = real_avxvnni();
  report_real("vpdpbusd zmm", real512);
  report_real("vpdpbusd ymm (AVX-VNNI)", real256);
  std::mt19937 rng(13);
  for (int t = 0; t < 1024; ++t) {
    int32_t acc[16];
    u32 a[16], b[16];
    for (int j = 0; j < 16; ++j) {
      acc[j] = t < 4 ? (j % 2 ? INT32_MAX : INT32_MIN) : int32_t(rng());
      a[j] = t < 2 ? 0xffffffffu : u32(rng());
      b[j] = t < 2 ? (t ? 0x7f7f7f7fu : 0x80808080u) : u32(rng());
    }
    int32_t e[16], e8[8], r[16];
    _mm512_storeu_si512(
        e, _mm512_dpbusd_epi32(_mm512_loadu_si512(acc), _mm512_loadu_si512(a), _mm512_loadu_si512(b)));
    const auto ld8 = [](const void* p) { return _mm256_loadu_si256(static_cast<const __m256i*>(p)); };
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(e8), _mm256_dpbusd_avx_epi32(ld8(acc), ld8(a), ld8(b)));
    for (int j = 0; j < 16; ++j) {
      int64_t s = acc[j];
      for (int q = 0; q < 4; ++q) s += int64_t(uint8_t(a[j] >> (8 * q))) * int64_t(int8_t(b[j] >> (8 * q)));
      REQUIRE(e[j] == int32_t(uint32_t(uint64_t(s))));
      if (j < 8) REQUIRE(e8[j] == e[j]);
    }
    if (real512) {
      real_dpbusd512(acc, a, b, r);
      for (int j = 0; j < 16; ++j) REQUIRE(e[j] == r[j]);
    }
    if (real256) {
      real_dpbusd256(acc, a, b, r);
      for (int j = 0; j < 8; ++j) REQUIRE(e8[j] == r[j]);
    }
  }
}

#else
#include <cstdio>

TEST_CASE("x86 emulation: shims") {
  std::printf(
      "SKIP: the x86 emulation shims need an optimised, unsanitized x86-64 build with SIMDe "
      "(libsimde-dev)\n");
}
#endif
