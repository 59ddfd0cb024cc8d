// GEMM with weights packed once at load: Y[M,N] = epilogue(X[M,K] · Wᵀ), W given as [N,K] (PyTorch Linear
// layout).
//
// Packed layout (fp32): N is cut into panels of L columns (the last one zero-padded); panel p holds, for
// k = 0..K-1, the L values W[p*L + j][k], j = 0..L-1, contiguously:
//
//     panel p:  k=0: w[pL+0][0] w[pL+1][0] ... w[pL+L-1][0] | k=1: ... | ... | k=K-1: ...
//
// The panel width L is chosen at packing time for the ISA that will run the matrix (the best GEMM variant's
// panel: 32 for AVX-512, 16 for AVX2, 48 for NEON, gemm_kernels.h); every variant whose tile width divides L
// can read it, so a matrix stays usable when the active level is lowered (tests, SURE_ISA). bf16 packing
// interleaves k pairs for vdpbf16ps: panel p, pair q holds (w[n][2q], w[n][2q+1]) for the L n, i.e. 2L bf16
// values; K is zero-padded to even. Activations are rounded to bf16 (RNE) on the fly and products are
// accumulated in fp32, at every ISA level (AVX512-BF16 natively, otherwise by widening).
//
// q8 (8-bit weights, llama.cpp q8_0-like): K is cut into blocks of kQ8Block = 32 (zero-padded); each weight
// row n and block b has one fp32 scale s = max|w| / 127 and 32 int8 values round(w / s) in [-127, 127] (never
// -128: the AVX2 kernel's sign trick needs -w representable). Panel p, block b holds 36·L bytes: first the
// int8 values in groups of 4 k, group g (k = 32b + 4g .. +3) holding the 4 values of column j at byte
// 4(gL + j), then the L scales (fp32). Activations are quantised the same way, per row and block of 32, while
// the A block is packed (gemm_detail), so every product is an exact int32 dot of one block, then
// acc += float(dot) · (s_x · s_w) in fp32 (kernels/gemm/gemm_kernels.h).
//
// Micro-kernels (see gemm_kernels.h) keep a full MR×NR tile of accumulators in registers over a K block, so
// Y is written exactly once per tile, by the epilogue, never read unless the epilogue adds a residual, and
// the residual may alias Y (in-place x += gamma ⊙ f(x)). Edge tiles compute on zero-padded panels and store
// only the valid part.
//
// Epilogue, in this order: z = acc + bias[n]; z = act(z); z *= gamma[n]; z += residual[m][n].
// Threading: the (M-block × N-block) task grid is split statically; every output element is reduced in the
// same order whatever the thread count, so results are bit-identical for any `threads` (the blocking,
// kernels/tuning.h, sets the K order and so the bits; it never depends on `threads`).
#pragma once

#include <cstdint>
#include <cstring>
#include <memory>

#include "kernels/gemm/q8_block.h"

namespace sure::kernels {

enum class Act : uint8_t { none, gelu, relu, silu };

struct Epilogue {
  const float* bias = nullptr;  // [N] or null
  Act act = Act::none;
  const float* gamma = nullptr;     // [N] LayerScale or null, applied after act
  const float* residual = nullptr;  // [M, ldr] or null; may alias Y (same element, same ld)
  int64_t ldr = 0;
};

enum class WType : uint8_t { f32, bf16, q8 };

class PackedMatrix {
 public:
  PackedMatrix() = default;
  // w: [N, K] with row stride ldw (elements), fp32 source; packed to `type` with panel width `panel`
  // (0: the panel of the GEMM variant the active ISA level runs for `type`).
  static PackedMatrix pack(const float* w, int64_t ldw, int n, int k, WType type, int panel = 0);
  // w: [N, K] bf16 (raw uint16 bit patterns), packed as bf16.
  static PackedMatrix pack_bf16(const uint16_t* w, int64_t ldw, int n, int k, int panel = 0);
  // w: [N, K] already quantised (q: int8 in [-127, 127], row stride ldq; scales: [N, ceil(K/32)] row-major),
  // packed as q8.
  static PackedMatrix pack_q8(const int8_t* q, int64_t ldq, const float* scales, int n, int k, int panel = 0);

  int n() const { return n_; }
  int k() const { return k_; }
  WType type() const { return type_; }
  bool empty() const { return !data_; }
  int64_t bytes() const { return bytes_; }
  const void* data() const { return data_.get(); }
  int panel() const { return panel_; }  // panel width L
  int panels() const { return (n_ + panel_ - 1) / panel_; }
  int k_padded() const {
    return type_ == WType::bf16 ? (k_ + 1) & ~1
           : type_ == WType::q8 ? (k_ + kQ8Block - 1) / kQ8Block * kQ8Block
                                : k_;
  }

 private:
  struct Free {
    void operator()(void* p) const;
  };
  std::unique_ptr<void, Free> data_;
  int64_t bytes_ = 0;
  int n_ = 0, k_ = 0, panel_ = 16;
  WType type_ = WType::f32;
  static PackedMatrix allocate(int n, int k, WType type, int panel);
};

// Y[M, N] (row stride ldy) = epilogue(X[M, K] (row stride ldx) · Wᵀ). Y must not overlap X.
void gemm(int m, const float* x, int64_t ldx, const PackedMatrix& w, float* y, int64_t ldy,
          const Epilogue& ep = {}, int threads = 1);

// An A operand given by rows on demand instead of stored (the convolution's im2col): fill(ctx, i0, rows, k0,
// n, out) writes A[i0 + r][k0 + j] to out[r·n + j] for r < rows, j < n. The GEMM calls it while packing A,
// one micro-panel's rows of one K block at a time, into a per-thread scratch of a few KB, so A is never
// stored whole; it is called from the GEMM's threads concurrently and must be pure.
struct ARows {
  void (*fill)(const void* ctx, int i0, int rows, int64_t k0, int n, float* out);
  const void* ctx;
};

// gemm() on an A given by rows; bit-identical to gemm() on the same values stored as a matrix.
void gemm(int m, const ARows& x, const PackedMatrix& w, float* y, int64_t ldy, const Epilogue& ep = {},
          int threads = 1);

// Reference: unpacked fp32 W [N, K], the same epilogue, straightforward loops (double-free of any tiling).
void gemm_reference(int m, int n, int k, const float* x, int64_t ldx, const float* w, int64_t ldw, float* y,
                    int64_t ldy, const Epilogue& ep);

// fp32 -> bf16 with round-to-nearest-even (NaN stays a quiet NaN); bf16 -> fp32 exact. The one definition of
// the rounding, branch-free so loops over it vectorise; `static` so that the copies inlined into kernel files
// built with different ISA flags never merge.
static inline uint16_t f32_to_bf16(float v) {
  uint32_t u;
  std::memcpy(&u, &v, 4);
  const uint32_t rounded = (u + 0x7fffu + ((u >> 16) & 1u)) >> 16;
  return static_cast<uint16_t>((u & 0x7fffffffu) > 0x7f800000u ? (u >> 16) | 0x40u : rounded);
}
static inline float bf16_to_f32(uint16_t v) {
  const uint32_t u = uint32_t(v) << 16;
  float f;
  std::memcpy(&f, &u, 4);
  return f;
}
void f32_to_bf16_n(const float* x, uint16_t* y, int64_t n);  // y[i] = f32_to_bf16(x[i]), vectorised

// The one q8 quantiser, quantize_q8_block: kernels/gemm/q8_block.h.

}  // namespace sure::kernels
