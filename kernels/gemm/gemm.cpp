// GEMM driver: weight packing, A packing per task, the task grid, micro-kernel dispatch and the epilogue.
#include "kernels/gemm/gemm.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <new>
#include <stdexcept>
#include <string>
#include <vector>

#include "kernels/activation/activation.h"
#include "kernels/check.h"
#include "kernels/cpu.h"
#include "kernels/flops.h"
#include "kernels/gemm/gemm_kernels.h"
#include "kernels/huge_pages.h"
#include "kernels/parallel.h"
#include "kernels/profile/profile.h"
#include "kernels/tuning.h"

namespace sure::kernels {
namespace gd = gemm_detail;

namespace gemm_detail {

int q8_a_bytes(const GemmVariant& v) {
  return v.q8_row_sums ? kQ8Block + 8 : kQ8Block + 4;
}

void q8_add_row_sums(int mr, int kc, int8_t* a) {
  check(mr <= kMaxQ8Rows, "gemm", "q8 row sums: micro-panel taller than kMaxQ8Rows");
  for (int kb = 0; kb < kc / kQ8Block; ++kb, a += (kQ8Block + 8) * mr) {
    int16_t s[4 * kMaxQ8Rows] = {};  // byte i of row r's groups at 4r + i: contiguous, so it vectorises
    for (int g = 0; g < kQ8Block / 4; ++g)
      for (int j = 0; j < 4 * mr; ++j) s[j] = int16_t(s[j] + a[4 * g * mr + j]);
    int32_t* sums = reinterpret_cast<int32_t*>(a + (kQ8Block + 4) * mr);
    for (int r = 0; r < mr; ++r) sums[r] = -128 * (s[4 * r] + s[4 * r + 1] + s[4 * r + 2] + s[4 * r + 3]);
  }
}

}  // namespace gemm_detail

namespace {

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

// The one list of GEMM variants, best first per weight type. Default blockings are the measured best of
// each ISA (`suremap bench kernels --sweep`; docs/performance/): AVX-512 and the VNNI kernels on AMD Zen 5,
// AVX2 on AMD Zen 3. NEON: not measured (no ARM machine here): kc = 256 keeps the 12-wide B slice (12 KB) in a
// 32 KB L1, the 96 × 256 A block (96 KB) in L2. q8: a byte per weight keeps the B slice of kc = 1024 in L1
// (18 KB at 16 columns, 36 KB at 32), so the kernel runs more blocks per call (its per-call set-up and tile
// store amortised), and mc = 200 keeps the A block and the task's C block in L2.
// clang-format off
constexpr GemmVariant kVariants[] = {
    // {name, ISA, feature}, type, mr, nr, panel, kernel (f32, bf16), A packer (f32, bf16), row kernel,
    // blocking {kc, mc, nc}, A words per bf16 pair
    SURE_IF_AVX512({{"f32_gemm_14x32__avx512", Isa::avx512}, WType::f32, 14, 32, 32, gd::f32_gemm_14x32__avx512,
                    nullptr, gd::f32_pack_a_14__avx512, nullptr, gd::f32_gemm_1x32__avx512, {512, 112, 256}})
    SURE_IF_AVX2({{"f32_gemm_6x16__avx2", Isa::avx2}, WType::f32, 6, 16, 16, gd::f32_gemm_6x16__avx2, nullptr,
                  gd::f32_pack_a_6__avx2, nullptr, nullptr, {512, 396, 256}})
    SURE_IF_NEON({{"f32_gemm_8x12__neon", Isa::neon}, WType::f32, 8, 12, 48, gd::f32_gemm_8x12__neon, nullptr,
                  nullptr, nullptr, nullptr, {256, 96, 192}})
    {{"f32_gemm_4x16__scalar", Isa::scalar}, WType::f32, 4, 16, 16, gd::f32_gemm_4x16__scalar, nullptr,
     nullptr, nullptr, nullptr, {512, 32, 256}},
    SURE_IF_AVX512({{"bf16_gemm_14x32__avx512bf16", Isa::avx512, Feature::avx512_bf16}, WType::bf16, 14, 32, 32,
                    nullptr, gd::bf16_gemm_14x32__avx512bf16, nullptr, gd::bf16_pack_a_14__avx512bf16, nullptr,
                    {512, 112, 256}})
    SURE_IF_NEON({{"bf16_gemm_8x12__neonbf16", Isa::neon, Feature::arm_bf16}, WType::bf16, 8, 12, 48, nullptr,
                  gd::bf16_gemm_8x12__neonbf16, nullptr, nullptr, nullptr, {256, 96, 192}})
    SURE_IF_AVX2({{"bf16_gemm_6x16__avx2", Isa::avx2}, WType::bf16, 6, 16, 16, nullptr, gd::bf16_gemm_6x16__avx2,
                  nullptr, gd::bf16_pack_a_6__avx2, nullptr, {512, 396, 256}, 2})
    {{"bf16_gemm_4x16__scalar", Isa::scalar}, WType::bf16, 4, 16, 16, nullptr, gd::bf16_gemm_4x16__scalar,
     nullptr, nullptr, nullptr, {512, 32, 256}},
    // q8: every variant reads a 16- or 32-wide panel of 4-k groups and its own A micro-panels (gemm.h).
    SURE_IF_AVX512({.info = {"q8_gemm_8x32__avx512vnni", Isa::avx512, Feature::avx512_vnni}, .type = WType::q8,
                    .mr = 8, .nr = 32, .panel = 32, .blocking = {1024, 200, 256},
                    .q8 = gd::q8_gemm_8x32__avx512vnni, .pack_q8 = gd::q8_pack_a_8__avx512vnni,
                    .q8_row_sums = true})
    SURE_IF_AVX2({.info = {"q8_gemm_4x16__avx2vnni", Isa::avx2, Feature::avx_vnni}, .type = WType::q8, .mr = 4,
                  .nr = 16, .panel = 16, .blocking = {1024, 200, 256}, .q8 = gd::q8_gemm_4x16__avx2vnni,
                  .pack_q8 = gd::q8_pack_a_4__avx2vnni, .q8_row_sums = true})
    SURE_IF_NEON({.info = {"q8_gemm_4x16__neoni8mm", Isa::neon, Feature::arm_i8mm}, .type = WType::q8, .mr = 4,
                  .nr = 16, .panel = 16, .blocking = {256, 96, 192}, .q8 = gd::q8_gemm_4x16__neoni8mm})
    SURE_IF_NEON({.info = {"q8_gemm_4x16__neondot", Isa::neon, Feature::arm_dotprod}, .type = WType::q8, .mr = 4,
                  .nr = 16, .panel = 16, .blocking = {256, 96, 192}, .q8 = gd::q8_gemm_4x16__neondot})
    SURE_IF_AVX2({.info = {"q8_gemm_4x16__avx2", Isa::avx2}, .type = WType::q8, .mr = 4, .nr = 16, .panel = 16,
                  .blocking = {1024, 200, 256}, .q8 = gd::q8_gemm_4x16__avx2,
                  .pack_q8 = gd::q8_pack_a_4__avx2})
    {.info = {"q8_gemm_4x16__scalar", Isa::scalar}, .type = WType::q8, .mr = 4, .nr = 16, .panel = 16,
     .blocking = {512, 32, 256}, .q8 = gd::q8_gemm_4x16__scalar},
};
// clang-format on

// Per-thread scratch: the packed A block (all of K) and the task's C accumulator; grows to the largest task
// once, then reused. A thread's consecutive tasks of one gemm call usually share their M block (the static
// split hands out contiguous task ranges, N blocks innermost), so the packed A block is kept and reused
// while (call, m0) stays the same instead of being repacked for every N block.
struct Scratch {
  std::vector<float, AlignedAlloc<float>> a, c;
  std::vector<float> rows;  // an ARows A: one micro-panel's rows of one K block, before packing
  uint64_t a_call = 0;      // gemm call whose A block is packed in `a` (0: none)
  int a_m0 = -1;
};
std::atomic<uint64_t> g_gemm_calls{0};
Scratch& scratch() {
  thread_local Scratch s;
  return s;
}

// Packs rows [m0, m0+rows) of X (k columns) into ceil(rows/mr) micro-panels a[p*mr + r], zero-padding
// missing rows: with the variant's panel packer when it has one, else row by row (contiguous reads; the
// strided writes stay in L1).
void pack_a_f32(const GemmVariant& v, const float* x, int64_t ldx, int rows, int k, float* out) {
  const int mr = v.mr;
  for (int r0 = 0; r0 < rows; r0 += mr) {
    const int nr = std::min(mr, rows - r0);
    if (v.pack_f32) {
      v.pack_f32(x + r0 * ldx, ldx, nr, k, out);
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
// are zero padding. The variant's packer when it has one, else row by row.
void pack_a_bf16(const GemmVariant& v, const float* x, int64_t ldx, int rows, int kvalid, int kc,
                 uint32_t* out) {
  const int mr = v.mr;
  const int64_t kp = kc / 2;
  for (int r0 = 0; r0 < rows; r0 += mr) {
    const int nr = std::min(mr, rows - r0);
    if (v.pack_bf16) {
      v.pack_bf16(x + r0 * ldx, ldx, nr, kvalid, kp, out);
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
    out += kp * mr * v.a_words;
  }
}

// The q8 A micro-panels of rows [0, rows) of X (kvalid real columns of a K block of kc, a multiple of 32):
// per micro-panel and block, the mr rows' int8 values in groups of 4 k, then their mr scales
// (gemm_kernels.h); rows past `rows` and columns past kvalid are zero. The variant's packer when it has one,
// else row by row. Quantising here is the only pass over the activations.
void pack_a_q8(const GemmVariant& v, const float* x, int64_t ldx, int rows, int kvalid, int kc, int8_t* out) {
  const int mr = v.mr, stride = gd::q8_a_bytes(v) * mr;
  int8_t q[kQ8Block];
  for (int r0 = 0; r0 < rows; r0 += mr) {
    if (v.pack_q8) {
      v.pack_q8(x + r0 * ldx, ldx, std::min(mr, rows - r0), kvalid, kc, out);
      if (v.q8_row_sums) gd::q8_add_row_sums(mr, kc, out);
      out += int64_t(kc / kQ8Block) * stride;
      continue;
    }
    for (int kb = 0; kb < kc; kb += kQ8Block, out += stride) {
      float* scales = reinterpret_cast<float*>(out + kQ8Block * mr);
      for (int r = 0; r < mr; ++r) {
        const int n = r0 + r < rows ? std::clamp(kvalid - kb, 0, kQ8Block) : 0;
        scales[r] = quantize_q8_block(x + (r0 + r) * ldx + kb, n, q);
        for (int g = 0; g < kQ8Block / 4; ++g) std::memcpy(out + 4 * (g * mr + r), q + 4 * g, 4);
      }
    }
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

// One call's fixed facts, shared by its tasks.
struct Call {
  const GemmVariant& v;
  GemmBlocking b;
  int m;
  const float* x;
  int64_t ldx;
  const PackedMatrix& w;
  bool row_kernel;  // m == 1 with a one-row kernel: A needs no packing, its panel is the row itself
  uint64_t id;
  const ARows* src;  // A given by rows (x unused), or null
  bool bf16() const { return w.type() == WType::bf16; }
  bool q8() const { return w.type() == WType::q8; }
  // floats (bf16 pairs, or 4-byte words of q8 values, scales and row sums: 36 or 40 bytes per 32) per packed
  // K block
  size_t a_block() const {
    return q8() ? size_t(b.mc) * b.kc / kQ8Block * (gd::q8_a_bytes(v) / 4) : size_t(b.mc) * b.kc;
  }
};

// Packs rows of X (kvalid real columns, row stride ldx) as one K block of kc columns at dst, in the weight
// type's A layout.
void pack_k_block(const Call& c, const float* x, int64_t ldx, int rows, int kvalid, int kc, float* dst) {
  if (c.q8())
    pack_a_q8(c.v, x, ldx, rows, kvalid, kc, reinterpret_cast<int8_t*>(dst));
  else if (!c.bf16())
    pack_a_f32(c.v, x, ldx, rows, kc, dst);  // fp32: kvalid == kc
  else
    pack_a_bf16(c.v, x, ldx, rows, kvalid, kc, reinterpret_cast<uint32_t*>(dst));
}

// 4-byte words of one packed micro-panel in a K block of kc (the stride run_k_block reads them at).
int64_t a_panel_words(const Call& c, int kc) {
  const int64_t mr = c.v.mr;
  return c.q8()     ? mr * kc / kQ8Block * (gd::q8_a_bytes(c.v) / 4)
         : c.bf16() ? mr * (kc / 2) * c.v.a_words
                    : mr * kc;
}

// The K block [pc, pc + kc) of rows [m0, m0 + rows) of an A given by rows: each micro-panel's rows (kvalid
// columns) filled into s.rows, then packed as stored rows are.
void pack_k_block_rows(const Call& c, int m0, int rows, int pc, int kvalid, int kc, float* dst, Scratch& s) {
  const int mr = c.v.mr;
  s.rows.resize(size_t(mr) * kvalid);
  for (int r0 = 0; r0 < rows; r0 += mr, dst += a_panel_words(c, kc)) {
    const int nr = std::min(mr, rows - r0);
    c.src->fill(c.src->ctx, m0 + r0, nr, pc, kvalid, s.rows.data());
    pack_k_block(c, s.rows.data(), kvalid, nr, kvalid, kc, dst);
  }
}

// Packs the task's A block (rows [m0, m0 + rows), all of K) into s.a unless it is there already.
void pack_a_block(const Call& c, int m0, int rows, Scratch& s) {
  if (c.row_kernel || (s.a_call == c.id && s.a_m0 == m0)) return;
  const int k = c.w.k(), kp = c.w.k_padded();
  s.a.resize(c.a_block() * ((kp + c.b.kc - 1) / c.b.kc));
  for (int pc = 0; pc < kp; pc += c.b.kc) {
    const int kc = std::min(c.b.kc, kp - pc), kvalid = std::min(kc, k - pc);
    float* dst = s.a.data() + c.a_block() * (pc / c.b.kc);
    if (c.src)
      pack_k_block_rows(c, m0, rows, pc, kvalid, kc, dst, s);
    else
      pack_k_block(c, c.x + m0 * c.ldx + pc, c.ldx, rows, kvalid, kc, dst);
  }
  s.a_call = c.id;
  s.a_m0 = m0;
}

// One K block of a task: every panel of the N block, each NR slice of it, every micro-panel of the M block.
// The slice of B stays in L1 while the micro-panels sweep it.
void run_k_block(const Call& c, int pc, int kc, int rows, int p0, int p1, const float* a_pc, float* ct,
                 int64_t ldt) {
  const GemmVariant& v = c.v;
  const int L = c.w.panel(), kp = c.w.k_padded();
  for (int p = p0; p < p1; ++p)
    for (int s = 0; s < L / v.nr; ++s) {
      float* tile = ct + (p - p0) * L + s * v.nr;
      const int64_t b_off = (int64_t(p) * kp + pc) * L;
      for (int r0 = 0; r0 < rows; r0 += v.mr) {
        if (c.q8()) {
          // Block stride 36·L bytes: the panel's blocks, then this slice's columns (values and scales alike).
          const int8_t* b = static_cast<const int8_t*>(c.w.data()) + b_off / kQ8Block * 36 + 4 * s * v.nr;
          const int8_t* a =
              reinterpret_cast<const int8_t*>(a_pc) + int64_t(r0) * kc / kQ8Block * gd::q8_a_bytes(v);
          v.q8(kc / kQ8Block, a, b, L, tile + r0 * ldt, ldt, pc > 0);
        } else if (!c.bf16()) {
          const float* b = static_cast<const float*>(c.w.data()) + b_off + s * v.nr;
          (c.row_kernel ? v.f32_row : v.f32)(kc, a_pc + int64_t(r0) * kc, b, L, tile + r0 * ldt, ldt, pc > 0);
        } else {
          const uint16_t* b = static_cast<const uint16_t*>(c.w.data()) + b_off + 2 * s * v.nr;
          const uint32_t* a = reinterpret_cast<const uint32_t*>(a_pc) + int64_t(r0) * (kc / 2) * v.a_words;
          v.bf16(kc / 2, a, b, 2 * L, tile + r0 * ldt, ldt, pc > 0);
        }
      }
    }
}

// The call's task grid: (M block × N block) tasks, split statically over the threads.
void run_tasks(const Call& c, float* y, int64_t ldy, const Epilogue& ep, int threads) {
  const GemmBlocking& b = c.b;
  const PackedMatrix& w = c.w;
  const int m_blocks = (c.m + b.mc - 1) / b.mc;
  const int panels_per_task = b.nc / w.panel();
  const int n_blocks = (w.panels() + panels_per_task - 1) / panels_per_task;
  const int kp = w.k_padded();
  parallel_for(int64_t(m_blocks) * n_blocks, threads, [&](int64_t task) {
    const int m0 = int(task / n_blocks) * b.mc, rows = std::min(b.mc, c.m - m0);
    const int p0 = int(task % n_blocks) * panels_per_task, p1 = std::min(w.panels(), p0 + panels_per_task);
    Scratch& s = scratch();
    s.c.resize(size_t(b.mc) * b.nc);
    pack_a_block(c, m0, rows, s);
    // K blocks outermost: the A block (mc × kc) stays in L2; partial sums live in the task's C buffer, so Y
    // is written once, by the epilogue.
    for (int pc = 0; pc < kp; pc += b.kc) {
      const float* a_pc = c.row_kernel ? c.x + pc : s.a.data() + c.a_block() * (pc / b.kc);
      run_k_block(c, pc, std::min(b.kc, kp - pc), rows, p0, p1, a_pc, s.c.data(), b.nc);
    }
    const int n0 = p0 * w.panel(), cols = std::min(w.n(), p1 * w.panel()) - n0;
    store_block(s.c.data(), b.nc, rows, cols, n0, y + m0 * ldy + n0, ldy, ep,
                ep.residual ? ep.residual + m0 * ep.ldr + n0 : nullptr);
  });
}

// Checks that `v` reads `w`, counts the call's flops and fits b.mc to m: M blocks of equal size (at most
// b.mc rows, a multiple of mr): 783 rows at mc = 396 are 396 + 387 rows.
GemmBlocking begin_call(const GemmVariant& v, GemmBlocking b, int m, const PackedMatrix& w) {
  if (!gemm_accepts(v, w)) precondition_failed("gemm", std::string(v.info.name) + " cannot read this matrix");
  count_flops(2.0 * m * w.n() * w.k());
  const int m_blocks = (m + b.mc - 1) / b.mc;
  b.mc = std::min(b.mc, ((m + m_blocks - 1) / m_blocks + v.mr - 1) / v.mr * v.mr);
  return b;
}

}  // namespace

std::span<const GemmVariant> gemm_variants() {
  return kVariants;
}

bool gemm_accepts(const GemmVariant& v, const PackedMatrix& w) {
  return v.type == w.type() && w.panel() % v.nr == 0;
}

void PackedMatrix::Free::operator()(void* p) const {
  huge_free(p);
}

PackedMatrix PackedMatrix::allocate(int n, int k, WType type, int panel) {
  if (panel == 0) {
    const GemmVariant* v =
        select_variant(gemm_variants(), [&](const GemmVariant& c) { return c.type == type; });
    panel = v->panel;
  }
  check(panel > 0 && panel % 16 == 0, "PackedMatrix", "panel width must be a multiple of 16");
  PackedMatrix pm;
  pm.n_ = n;
  pm.k_ = k;
  pm.panel_ = panel;
  pm.type_ = type;
  // Bytes per weight, times 8: 36 bytes per 32 for q8.
  const int64_t eighths = type == WType::bf16 ? 16 : type == WType::q8 ? 9 : 32;
  pm.bytes_ = int64_t(pm.panels()) * panel * pm.k_padded() * eighths / 8;
  const int64_t rounded = (std::max<int64_t>(pm.bytes_, 64) + 63) / 64 * 64;
  pm.data_.reset(huge_alloc(rounded));  // 2 MiB pages for the large matrices
  if (!pm.data_) throw std::bad_alloc();
  std::memset(pm.data_.get(), 0, rounded);
  return pm;
}

PackedMatrix PackedMatrix::pack(const float* w, int64_t ldw, int n, int k, WType type, int panel) {
  if (type == WType::q8) {
    const int kb = (k + kQ8Block - 1) / kQ8Block;
    std::vector<int8_t> q(size_t(n) * kb * kQ8Block);
    std::vector<float> scales(size_t(n) * kb);
    for (int j = 0; j < n; ++j)
      for (int b = 0; b < kb; ++b)
        scales[size_t(j) * kb + b] =
            quantize_q8_block(w + j * ldw + b * kQ8Block, std::min(kQ8Block, k - b * kQ8Block),
                              q.data() + (size_t(j) * kb + b) * kQ8Block);
    return pack_q8(q.data(), int64_t(kb) * kQ8Block, scales.data(), n, k, panel);
  }
  PackedMatrix pm = allocate(n, k, type, panel);
  const int L = pm.panel_, kp = pm.k_padded();
  for (int p = 0; p < pm.panels(); ++p) {
    const int cols = std::min(L, n - p * L);
    if (type == WType::f32) {
      float* dst = static_cast<float*>(pm.data_.get()) + int64_t(p) * L * kp;
      for (int j = 0; j < cols; ++j) {
        const float* src = w + int64_t(p * L + j) * ldw;
        for (int64_t q = 0; q < k; ++q) dst[q * L + j] = src[q];
      }
    } else {
      uint16_t* dst = static_cast<uint16_t*>(pm.data_.get()) + int64_t(p) * L * kp;
      for (int j = 0; j < cols; ++j) {
        const float* src = w + int64_t(p * L + j) * ldw;
        for (int64_t q = 0; q < k; ++q) dst[(q / 2) * 2 * L + 2 * j + (q & 1)] = f32_to_bf16(src[q]);
      }
    }
  }
  return pm;
}

PackedMatrix PackedMatrix::pack_bf16(const uint16_t* w, int64_t ldw, int n, int k, int panel) {
  PackedMatrix pm = allocate(n, k, WType::bf16, panel);
  const int L = pm.panel_, kp = pm.k_padded();
  for (int p = 0; p < pm.panels(); ++p) {
    const int cols = std::min(L, n - p * L);
    uint16_t* dst = static_cast<uint16_t*>(pm.data_.get()) + int64_t(p) * L * kp;
    for (int j = 0; j < cols; ++j) {
      const uint16_t* src = w + int64_t(p * L + j) * ldw;
      for (int64_t q = 0; q < k; ++q) dst[(q / 2) * 2 * L + 2 * j + (q & 1)] = src[q];
    }
  }
  return pm;
}

PackedMatrix PackedMatrix::pack_q8(const int8_t* q, int64_t ldq, const float* scales, int n, int k,
                                   int panel) {
  PackedMatrix pm = allocate(n, k, WType::q8, panel);
  const int L = pm.panel_, kb = pm.k_padded() / kQ8Block;
  for (int p = 0; p < pm.panels(); ++p)
    for (int b = 0; b < kb; ++b) {
      int8_t* dst = static_cast<int8_t*>(pm.data_.get()) + (int64_t(p) * kb + b) * 36 * L;
      float* sd = reinterpret_cast<float*>(dst + kQ8Block * L);
      const int kv = std::min(kQ8Block, k - b * kQ8Block);
      for (int j = 0; j < std::min(L, n - p * L); ++j) {
        const int8_t* src = q + int64_t(p * L + j) * ldq + b * kQ8Block;
        for (int i = 0; i < kv; ++i) dst[4 * ((i / 4) * L + j) + i % 4] = std::max<int8_t>(src[i], -127);
        sd[j] = scales[int64_t(p * L + j) * kb + b];
      }
    }
  return pm;
}

void gemm_with(const GemmVariant& v, GemmBlocking b, int m, const float* x, int64_t ldx,
               const PackedMatrix& w, float* y, int64_t ldy, const Epilogue& ep, int threads) {
  if (m <= 0 || w.n() <= 0) return;
  b = begin_call(v, b, m, w);
  run_tasks({v, b, m, x, ldx, w, m == 1 && v.f32_row != nullptr, ++g_gemm_calls, nullptr}, y, ldy, ep,
            threads);
}

void gemm_with(const GemmVariant& v, GemmBlocking b, int m, const ARows& x, const PackedMatrix& w, float* y,
               int64_t ldy, const Epilogue& ep, int threads) {
  if (m <= 0 || w.n() <= 0) return;
  b = begin_call(v, b, m, w);
  run_tasks({v, b, m, nullptr, 0, w, false, ++g_gemm_calls, &x}, y, ldy, ep, threads);
}

void gemm(int m, const float* x, int64_t ldx, const PackedMatrix& w, float* y, int64_t ldy,
          const Epilogue& ep, int threads) {
  ScopedOp timed(Op::gemm);
  const GemmVariant* v =
      select_variant(gemm_variants(), [&](const GemmVariant& c) { return gemm_accepts(c, w); });
  gemm_with(*v, gemm_blocking(*v), m, x, ldx, w, y, ldy, ep, threads);
}

void gemm(int m, const ARows& x, const PackedMatrix& w, float* y, int64_t ldy, const Epilogue& ep,
          int threads) {
  ScopedOp timed(Op::gemm);
  const GemmVariant* v =
      select_variant(gemm_variants(), [&](const GemmVariant& c) { return gemm_accepts(c, w); });
  gemm_with(*v, gemm_blocking(*v), m, x, w, y, ldy, ep, threads);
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

void f32_to_bf16_n(const float* x, uint16_t* y, int64_t n) {
  for (int64_t i = 0; i < n; ++i) y[i] = f32_to_bf16(x[i]);
}

}  // namespace sure::kernels
