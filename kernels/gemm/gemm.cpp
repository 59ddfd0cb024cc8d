// GEMM driver: weight packing, A packing per task, the task grid, micro-kernel dispatch and the epilogue.
#include "kernels/gemm/gemm.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <new>
#include <vector>

#include "kernels/activation/activation.h"
#include "kernels/cpu.h"
#include "kernels/flops.h"
#include "kernels/gemm/gemm_kernels.h"
#include "kernels/huge_pages.h"
#include "kernels/parallel.h"
#include "kernels/profile/profile.h"

namespace sure::kernels {
namespace gd = gemm_detail;
namespace {

constexpr int kPanelsPerTask = 8;       // N block = 8 panels = 256 columns
constexpr int kMicroPanelsPerTask = 8;  // M block = 8 micro-panels (112 rows at MR = 14)
constexpr int kKcF32 = 512;             // K block: 512 × 32 floats per panel slice (64 KiB, L2); measured
                                        // 0.88–0.94 → 1.01–1.02× OpenBLAS at K = 2048 vs kc = 256
constexpr int kKcBf16 = 512;            // 512 × 32 bf16 = 32 KiB per panel slice

template <class T>
struct AlignedAlloc {
  using value_type = T;
  AlignedAlloc() = default;
  template <class U>
  AlignedAlloc(const AlignedAlloc<U>&) {}
  T* allocate(size_t n) { return static_cast<T*>(std::aligned_alloc(64, (n * sizeof(T) + 63) / 64 * 64)); }
  void deallocate(T* p, size_t) { std::free(p); }
  bool operator==(const AlignedAlloc&) const { return true; }
};

gd::MicroKernels micro_kernels(Isa isa) {
  switch (isa) {
#if defined(SURE_KERNELS_AVX512)
    case Isa::avx512:
      // Without AVX512-BF16 hardware the bf16 path falls back to the AVX2 widening kernel (and its MR).
      if (cpu_features().avx512_bf16)
        return {14,
                gd::f32_gemm_14x32__avx512,
                gd::bf16_gemm_14x32__avx512bf16,
                gd::f32_pack_a_14__avx512,
                gd::bf16_pack_a_14__avx512bf16,
                gd::f32_gemm_1x32__avx512};
      return {14,      gd::f32_gemm_14x32__avx512, nullptr, gd::f32_pack_a_14__avx512,
              nullptr, gd::f32_gemm_1x32__avx512};
#endif
#if defined(SURE_KERNELS_AVX2)
    case Isa::avx2:
      return {6, gd::f32_gemm_6x32__avx2, gd::bf16_gemm_6x32__avx2, nullptr, nullptr, nullptr};
#endif
    default:
      return {4, gd::f32_gemm_4x32__scalar, gd::bf16_gemm_4x32__scalar, nullptr, nullptr, nullptr};
  }
}

// Per-thread scratch: the packed A block (all of K) and the task's C accumulator; grows to the largest task
// once, then reused. A thread's consecutive tasks of one gemm call usually share their M block (the static
// split hands out contiguous task ranges, N blocks innermost), so the packed A block is kept and reused
// while (call, m0) stays the same instead of being repacked for every N block.
struct Scratch {
  std::vector<float, AlignedAlloc<float>> a, c;
  uint64_t a_call = 0;  // gemm call whose A block is packed in `a` (0: none)
  int a_m0 = -1;
};
std::atomic<uint64_t> g_gemm_calls{0};
Scratch& scratch() {
  thread_local Scratch s;
  return s;
}

// Packs rows [m0, m0+rows) of X (k columns) into ceil(rows/mr) micro-panels a[p*mr + r], zero-padding
// missing rows: with the ISA's panel packer when it has one, else row by row (contiguous reads; the strided
// writes stay in L1).
void pack_a_f32(const gd::MicroKernels& mk, const float* x, int64_t ldx, int rows, int k, float* out) {
  const int mr = mk.mr;
  for (int r0 = 0; r0 < rows; r0 += mr) {
    const int nr = std::min(mr, rows - r0);
    if (mk.pack_f32) {
      mk.pack_f32(x + r0 * ldx, ldx, nr, k, out);
    } else {
      for (int r = 0; r < nr; ++r) {
        const float* src = x + (r0 + r) * ldx;
        for (int64_t p = 0; p < k; ++p) out[p * mr + r] = src[p];
      }
      for (int r = nr; r < mr; ++r)
        for (int64_t p = 0; p < k; ++p) out[p * mr + r] = 0.f;
    }
    out += int64_t(k) * mr;
  }
}

// The bf16 pairs a[q*mr + r] = (x[r][2q], x[r][2q+1]); kvalid columns are real, the rest of the (even) kc
// are zero padding. ISA packer when there is one, else row by row.
void pack_a_bf16(const gd::MicroKernels& mk, const float* x, int64_t ldx, int rows, int kvalid, int kc,
                 uint32_t* out) {
  const int mr = mk.mr;
  const int64_t kp = kc / 2;
  for (int r0 = 0; r0 < rows; r0 += mr) {
    const int nr = std::min(mr, rows - r0);
    if (mk.pack_bf16) {
      mk.pack_bf16(x + r0 * ldx, ldx, nr, kvalid, kp, out);
    } else {
      for (int r = 0; r < nr; ++r) {
        const float* row = x + (r0 + r) * ldx;
        for (int64_t q = 0; q < kp; ++q) {
          const uint32_t lo = f32_to_bf16(row[2 * q]);  // 2q < kvalid: kc is even, kvalid >= kc − 1
          const uint32_t hi = 2 * q + 1 < kvalid ? f32_to_bf16(row[2 * q + 1]) : 0u;
          out[q * mr + r] = lo | (hi << 16);
        }
      }
      for (int r = nr; r < mr; ++r)
        for (int64_t q = 0; q < kp; ++q) out[q * mr + r] = 0u;
    }
    out += kp * mr;
  }
}

// Applies the epilogue to the task's accumulators (rows × cols, row stride ldc) and stores them at y. The
// residual is read before y is written, element by element, so it may alias y.
void store_block(float* c, int64_t ldc, int rows, int cols, int n0, float* y, int64_t ldy, const Epilogue& ep,
                 const float* res) {
  const int64_t ldr = ep.ldr;
  for (int r = 0; r < rows; ++r) {
    float* t = c + r * ldc;
    if (ep.bias)
      for (int j = 0; j < cols; ++j) t[j] += ep.bias[n0 + j];
    if (ep.act != Act::none) activate(ep.act, t, cols);
    if (ep.gamma)
      for (int j = 0; j < cols; ++j) t[j] *= ep.gamma[n0 + j];
    float* yr = y + r * ldy;
    if (res) {
      const float* rr = res + r * ldr;
      for (int j = 0; j < cols; ++j) yr[j] = t[j] + rr[j];
    } else {
      std::memcpy(yr, t, sizeof(float) * cols);
    }
  }
}

}  // namespace

void PackedMatrix::Free::operator()(void* p) const {
  huge_free(p);
}

PackedMatrix PackedMatrix::allocate(int n, int k, WType type) {
  PackedMatrix pm;
  pm.n_ = n;
  pm.k_ = k;
  pm.type_ = type;
  const int64_t elem = type == WType::bf16 ? 2 : 4;
  pm.bytes_ = int64_t(pm.panels()) * kNr * pm.k_padded() * elem;
  const int64_t rounded = (std::max<int64_t>(pm.bytes_, 64) + 63) / 64 * 64;
  pm.data_.reset(huge_alloc(rounded));  // 2 MiB pages for the large matrices
  if (!pm.data_) throw std::bad_alloc();
  std::memset(pm.data_.get(), 0, rounded);
  return pm;
}

PackedMatrix PackedMatrix::pack(const float* w, int64_t ldw, int n, int k, WType type) {
  PackedMatrix pm = allocate(n, k, type);
  const int kp = pm.k_padded();
  for (int p = 0; p < pm.panels(); ++p) {
    const int cols = std::min(kNr, n - p * kNr);
    if (type == WType::f32) {
      float* dst = static_cast<float*>(pm.data_.get()) + int64_t(p) * kNr * kp;
      for (int j = 0; j < cols; ++j) {
        const float* src = w + int64_t(p * kNr + j) * ldw;
        for (int64_t q = 0; q < k; ++q) dst[q * kNr + j] = src[q];
      }
    } else {
      uint16_t* dst = static_cast<uint16_t*>(pm.data_.get()) + int64_t(p) * kNr * kp;
      for (int j = 0; j < cols; ++j) {
        const float* src = w + int64_t(p * kNr + j) * ldw;
        for (int64_t q = 0; q < k; ++q) dst[(q / 2) * 2 * kNr + 2 * j + (q & 1)] = f32_to_bf16(src[q]);
      }
    }
  }
  return pm;
}

PackedMatrix PackedMatrix::pack_bf16(const uint16_t* w, int64_t ldw, int n, int k) {
  PackedMatrix pm = allocate(n, k, WType::bf16);
  const int kp = pm.k_padded();
  for (int p = 0; p < pm.panels(); ++p) {
    const int cols = std::min(kNr, n - p * kNr);
    uint16_t* dst = static_cast<uint16_t*>(pm.data_.get()) + int64_t(p) * kNr * kp;
    for (int j = 0; j < cols; ++j) {
      const uint16_t* src = w + int64_t(p * kNr + j) * ldw;
      for (int64_t q = 0; q < k; ++q) dst[(q / 2) * 2 * kNr + 2 * j + (q & 1)] = src[q];
    }
  }
  return pm;
}

void gemm(int m, const float* x, int64_t ldx, const PackedMatrix& w, float* y, int64_t ldy,
          const Epilogue& ep, int threads) {
  ScopedOp timed(Op::gemm);
  if (m <= 0 || w.n() <= 0) return;
  count_flops(2.0 * m * w.n() * w.k());
  gd::MicroKernels mk = micro_kernels(active_isa());
  if (w.type() == WType::bf16 && !mk.bf16) mk = micro_kernels(Isa::avx2);
  const bool bf16 = w.type() == WType::bf16;
  const int mr = mk.mr, k = w.k(), kp = w.k_padded();
  const int kc_max = bf16 ? kKcBf16 : kKcF32;
  const int mc = mr * kMicroPanelsPerTask;
  const int m_blocks = (m + mc - 1) / mc;
  const int n_blocks = (w.panels() + kPanelsPerTask - 1) / kPanelsPerTask;
  constexpr int ldt = kPanelsPerTask * kNr;
  const uint64_t call = ++g_gemm_calls;
  // A single row needs no packing: its packed one-row panel is the row itself.
  const bool row_kernel = m == 1 && !bf16 && mk.f32_row;

  parallel_for(int64_t(m_blocks) * n_blocks, threads, [&](int64_t task) {
    const int mb = int(task / n_blocks), nb = int(task % n_blocks);
    const int m0 = mb * mc, rows = std::min(mc, m - m0);
    const int p0 = nb * kPanelsPerTask, p1 = std::min(w.panels(), p0 + kPanelsPerTask);
    Scratch& s = scratch();
    const int k_blocks = (kp + kc_max - 1) / kc_max;
    const size_t a_block = size_t(mc) * kc_max;  // floats per packed K block
    s.c.resize(size_t(mc) * ldt);
    if (!row_kernel && (s.a_call != call || s.a_m0 != m0)) {
      s.a.resize(a_block * k_blocks);
      for (int pc = 0; pc < kp; pc += kc_max) {
        const int kc = std::min(kc_max, kp - pc);
        float* dst = s.a.data() + a_block * (pc / kc_max);
        if (!bf16)
          pack_a_f32(mk, x + m0 * ldx + pc, ldx, rows, kc, dst);
        else
          pack_a_bf16(mk, x + m0 * ldx + pc, ldx, rows, std::min(kc, k - pc), kc,
                      reinterpret_cast<uint32_t*>(dst));
      }
      s.a_call = call;
      s.a_m0 = m0;
    }
    // K blocks outermost: the A block (mc × kc) stays in L2 and each panel's kc × 32 slice in L1 while the
    // micro-rows sweep it; partial sums live in the task's C buffer, so Y is written once, by the epilogue.
    for (int pc = 0; pc < kp; pc += kc_max) {
      const int kc = std::min(kc_max, kp - pc);
      const float* a_pc = row_kernel ? x + pc : s.a.data() + a_block * (pc / kc_max);
      for (int p = p0; p < p1; ++p) {
        float* ct = s.c.data() + (p - p0) * kNr;
        for (int r0 = 0; r0 < rows; r0 += mr) {
          if (!bf16) {
            const float* b = static_cast<const float*>(w.data()) + (int64_t(p) * kp + pc) * kNr;
            (row_kernel ? mk.f32_row : mk.f32)(kc, a_pc + int64_t(r0) * kc, b, ct + int64_t(r0) * ldt, ldt,
                                               pc > 0);
          } else {
            const uint16_t* b = static_cast<const uint16_t*>(w.data()) + (int64_t(p) * kp + pc) * kNr;
            const uint32_t* a = reinterpret_cast<const uint32_t*>(a_pc) + int64_t(r0) * (kc / 2);
            mk.bf16(kc / 2, a, b, ct + int64_t(r0) * ldt, ldt, pc > 0);
          }
        }
      }
    }
    const int n0 = p0 * kNr, cols = std::min(w.n(), p1 * kNr) - n0;
    store_block(s.c.data(), ldt, rows, cols, n0, y + m0 * ldy + n0, ldy, ep,
                ep.residual ? ep.residual + m0 * ep.ldr + n0 : nullptr);
  });
}

void gemm_reference(int m, int n, int k, const float* x, int64_t ldx, const float* w, int64_t ldw, float* y,
                    int64_t ldy, const Epilogue& ep) {
  std::vector<float> row(n);
  for (int i = 0; i < m; ++i) {
    for (int j = 0; j < n; ++j) {
      double acc = 0;
      for (int p = 0; p < k; ++p) acc += double(x[i * ldx + p]) * double(w[j * ldw + p]);
      row[j] = float(acc) + (ep.bias ? ep.bias[j] : 0.f);
    }
    if (ep.act != Act::none) activate_reference(ep.act, row.data(), n);
    for (int j = 0; j < n; ++j) {
      float v = row[j];
      if (ep.gamma) v *= ep.gamma[j];
      if (ep.residual) v += ep.residual[i * ep.ldr + j];
      y[i * ldy + j] = v;
    }
  }
}

namespace {
// Round to nearest even; a NaN stays a (quiet) NaN. Branch-free, so loops over it vectorise.
inline uint16_t round_to_bf16(float v) {
  uint32_t u;
  std::memcpy(&u, &v, 4);
  const uint32_t rounded = (u + 0x7fffu + ((u >> 16) & 1u)) >> 16;
  return static_cast<uint16_t>((u & 0x7fffffffu) > 0x7f800000u ? (u >> 16) | 0x40u : rounded);
}
}  // namespace

uint16_t f32_to_bf16(float v) {
  return round_to_bf16(v);
}

void f32_to_bf16_n(const float* x, uint16_t* y, int64_t n) {
  for (int64_t i = 0; i < n; ++i) y[i] = round_to_bf16(x[i]);
}

float bf16_to_f32(uint16_t v) {
  const uint32_t u = uint32_t(v) << 16;
  float f;
  std::memcpy(&f, &u, 4);
  return f;
}

}  // namespace sure::kernels
