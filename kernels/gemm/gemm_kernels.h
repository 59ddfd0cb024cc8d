// GEMM micro-kernel contract and the variant table (the public API is gemm.h).
//
// A micro-kernel computes one MR×NR tile over one K block (KC values) with every accumulator in registers:
//
//   tile[r][j] (+)= Σ_{k<KC} a[k][r] · b[k][j]      r < MR, j < NR
//
//   a: packed A micro-panel of this K block, k-major: a[k*MR + r] (rows past the matrix edge are zero)
//   b: NR columns of one packed weight panel (gemm.h layout, panel width L, a multiple of NR), at this K
//      block: b[k*ldb + j] with ldb = L; the driver calls the kernel on each NR-wide slice of a panel
//   tile: MR×NR floats, row stride ldt (64-byte aligned rows): written when !accumulate (never read), added
//   to
//         when accumulate (later K blocks)
//
// bf16 kernels take K/2 pairs: a is uint32 pairs a[q*MR + r] = bf16(A[r][2q]) | bf16(A[r][2q+1]) << 16, or,
// for a variant with a_words = 2, the pair pre-widened to two floats (its packer's layout), and b the
// interleaved bf16 panel (gemm.h): pair q of column j at b[q*ldb + 2j], ldb = 2L. The caller applies the
// epilogue to the tile and stores only the valid part, so edge tiles need no special code here. Kernels are
// single-threaded and pure.
//
// q8 kernels take K/32 blocks. a: per block, the MR rows' int8 values in groups of 4 k (group g, row r at
// byte 4(g·MR + r)), then MR fp32 scales: 36·MR bytes per block. b: the NR columns of one q8 panel (gemm.h
// layout, panel width ldb = L) at this block: int8 of column j, group g at b[4(g·L + j)], its scale at float
// offset 32L bytes on, blocks 36·L bytes apart. Per block the kernel forms the exact int32 dot d[r][j] (a in
// [-128, 127], b in [-127, 127]: no intermediate can saturate) and accumulates acc[r][j] += float(d) ·
// (sa[r] · sb[j]) in fp32 with separate rounding of each operation (no FMA), acc starting at 0, so every
// variant's result is bit-identical to the scalar one. A variant with q8_row_sums reads, after the scales,
// MR int32 −128 · Σa (the block's row sums, written by the driver after its packer: 40·MR bytes per block),
// the correction of vpdpbusd's unsigned operand when the weights are made unsigned by b + 128.
//
// Blocking (per variant, tunable at run time, kernels/tuning.h): the driver cuts M into blocks of MC rows and
// N into blocks of NC columns; one (M block × N block) pair is one task, tasks are split statically over the
// threads (N blocks innermost, so a thread's consecutive tasks share their packed A block). Within a task, K
// blocks are outermost (the A block, MC × KC, stays in L2), then the panels and their NR slices (one KC × NR
// slice of B stays in L1), then the MR-row micro-panels.
#pragma once

#include <cstdint>
#include <span>

#include "kernels/gemm/gemm.h"
#include "kernels/registry.h"

namespace sure::kernels::gemm_detail {

using F32Kernel = void (*)(int64_t k, const float* a, const float* b, int64_t ldb, float* tile, int64_t ldt,
                           bool accumulate);
using Bf16Kernel = void (*)(int64_t kpairs, const uint32_t* a, const uint16_t* b, int64_t ldb, float* tile,
                            int64_t ldt, bool accumulate);

using Q8Kernel = void (*)(int64_t kblocks, const int8_t* a, const int8_t* b, int64_t ldb, float* tile,
                          int64_t ldt, bool accumulate);

// Packs one A micro-panel: rows (<= MR) rows of X, k columns, into a[p*MR + r], rows past `rows` zero. The
// bf16 form packs kpairs pairs of which the first kvalid columns are real (the rest zero).
using F32PackA = void (*)(const float* x, int64_t ldx, int rows, int64_t k, float* a);
using Bf16PackA = void (*)(const float* x, int64_t ldx, int rows, int kvalid, int64_t kpairs, uint32_t* a);
// The q8 form packs the kc / 32 blocks (36·MR bytes each, the layout above) of which the first kvalid
// columns are real, quantised with quantize_q8_block (kernels/gemm/q8_block.h), bit for bit.
using Q8PackA = void (*)(const float* x, int64_t ldx, int rows, int kvalid, int kc, int8_t* a);

void f32_gemm_4x16__scalar(int64_t k, const float* a, const float* b, int64_t ldb, float* tile, int64_t ldt,
                           bool accumulate);
void bf16_gemm_4x16__scalar(int64_t kpairs, const uint32_t* a, const uint16_t* b, int64_t ldb, float* tile,
                            int64_t ldt, bool accumulate);
void q8_gemm_4x16__scalar(int64_t kblocks, const int8_t* a, const int8_t* b, int64_t ldb, float* tile,
                          int64_t ldt, bool accumulate);

#if defined(SURE_KERNELS_AVX2)
void f32_gemm_6x16__avx2(int64_t k, const float* a, const float* b, int64_t ldb, float* tile, int64_t ldt,
                         bool accumulate);
void f32_pack_a_6__avx2(const float* x, int64_t ldx, int rows, int64_t k, float* a);
void bf16_gemm_6x16__avx2(int64_t kpairs, const uint32_t* a, const uint16_t* b, int64_t ldb, float* tile,
                          int64_t ldt, bool accumulate);  // a pre-widened: bf16_pack_a_6__avx2
void bf16_pack_a_6__avx2(const float* x, int64_t ldx, int rows, int kvalid, int64_t kpairs, uint32_t* a);
void q8_gemm_4x16__avx2(int64_t kblocks, const int8_t* a, const int8_t* b, int64_t ldb, float* tile,
                        int64_t ldt, bool accumulate);  // vpmaddubsw on |a| and sign(b, a), vpmaddwd
void q8_pack_a_4__avx2(const float* x, int64_t ldx, int rows, int kvalid, int kc, int8_t* a);
void q8_gemm_4x16__avx2vnni(int64_t kblocks, const int8_t* a, const int8_t* b, int64_t ldb, float* tile,
                            int64_t ldt, bool accumulate);  // AVX-VNNI vpdpbusd (ymm), row sums
void q8_pack_a_4__avx2vnni(const float* x, int64_t ldx, int rows, int kvalid, int kc, int8_t* a);
#endif
#if defined(SURE_KERNELS_NEON)
void f32_gemm_8x12__neon(int64_t k, const float* a, const float* b, int64_t ldb, float* tile, int64_t ldt,
                         bool accumulate);
void bf16_gemm_8x12__neonbf16(int64_t kpairs, const uint32_t* a, const uint16_t* b, int64_t ldb, float* tile,
                              int64_t ldt, bool accumulate);  // FEAT_BF16 (BFDOT)
void q8_gemm_4x16__neondot(int64_t kblocks, const int8_t* a, const int8_t* b, int64_t ldb, float* tile,
                           int64_t ldt, bool accumulate);  // FEAT_DotProd (SDOT)
void q8_gemm_4x16__neoni8mm(int64_t kblocks, const int8_t* a, const int8_t* b, int64_t ldb, float* tile,
                            int64_t ldt, bool accumulate);  // FEAT_I8MM (SMMLA)
#endif
#if defined(SURE_KERNELS_AVX512)
void f32_gemm_14x32__avx512(int64_t k, const float* a, const float* b, int64_t ldb, float* tile, int64_t ldt,
                            bool accumulate);
void f32_gemm_1x32__avx512(int64_t k, const float* a, const float* b, int64_t ldb, float* tile, int64_t ldt,
                           bool accumulate);
void f32_pack_a_14__avx512(const float* x, int64_t ldx, int rows, int64_t k, float* a);
void bf16_gemm_14x32__avx512bf16(int64_t kpairs, const uint32_t* a, const uint16_t* b, int64_t ldb,
                                 float* tile, int64_t ldt, bool accumulate);
void bf16_pack_a_14__avx512bf16(const float* x, int64_t ldx, int rows, int kvalid, int64_t kpairs,
                                uint32_t* a);
void q8_gemm_8x32__avx512vnni(int64_t kblocks, const int8_t* a, const int8_t* b, int64_t ldb, float* tile,
                              int64_t ldt, bool accumulate);  // AVX512-VNNI vpdpbusd (zmm), row sums
void q8_pack_a_8__avx512vnni(const float* x, int64_t ldx, int rows, int kvalid, int kc, int8_t* a);
#endif

}  // namespace sure::kernels::gemm_detail

namespace sure::kernels {

struct GemmBlocking {
  int kc;  // K block (even for bf16, a multiple of 32 for q8)
  int mc;  // rows per task, a multiple of mr
  int nc;  // columns per task, a multiple of the panel width
};

// One GEMM variant: a micro-kernel, its tile, the panel width it packs weights to, its A packer and its
// default blocking (the measured best on its ISA).
struct GemmVariant {
  VariantInfo info;
  WType type;  // the weights it reads
  int mr, nr;  // micro-tile
  int panel;   // the panel width weights are packed to for this variant (a multiple of nr)
  gemm_detail::F32Kernel f32 = nullptr;      // type == f32
  gemm_detail::Bf16Kernel bf16 = nullptr;    // type == bf16
  gemm_detail::F32PackA pack_f32 = nullptr;  // null: the generic packer
  gemm_detail::Bf16PackA pack_bf16 = nullptr;
  gemm_detail::F32Kernel f32_row = nullptr;  // one-row f32 kernel for m == 1 (a = the row itself), or null
  GemmBlocking blocking{};
  int a_words = 1;  // bf16: 32-bit words per (pair, row) of the packed A (2: pre-widened by its packer)
  gemm_detail::Q8Kernel q8 = nullptr;      // type == q8 (A: 36·mr bytes per block)
  gemm_detail::Q8PackA pack_q8 = nullptr;  // null: the generic q8 packer
  bool q8_row_sums = false;  // A blocks carry −128 · Σa of each row after the scales (40·mr bytes a block)
};

// Every GEMM variant, best first per weight type; the scalar ones (any panel width) last.
std::span<const GemmVariant> gemm_variants();

// Whether `v` can read matrix `w`: the same weight type and a panel width that is a multiple of v.nr.
bool gemm_accepts(const GemmVariant& v, const PackedMatrix& w);

// gemm() with a given variant and blocking (tests, benchmarks, the blocking sweep); throws
// std::invalid_argument if !gemm_accepts(v, w). gemm() is gemm_with(selected variant, gemm_blocking(it)).
void gemm_with(const GemmVariant& v, GemmBlocking b, int m, const float* x, int64_t ldx,
               const PackedMatrix& w, float* y, int64_t ldy, const Epilogue& ep, int threads);
// The same on an A given by rows (gemm.h).
void gemm_with(const GemmVariant& v, GemmBlocking b, int m, const ARows& x, const PackedMatrix& w, float* y,
               int64_t ldy, const Epilogue& ep, int threads);

}  // namespace sure::kernels

namespace sure::kernels::gemm_detail {

// Bytes per row and block of v's packed q8 A: the 32 values and the scale, then −128 · Σa with q8_row_sums.
int q8_a_bytes(const GemmVariant& v);
// Writes −128 · Σa of each row and block of one packed micro-panel (kc / 32 blocks of 40·mr bytes, values
// and scales already packed) after the block's scales.
inline constexpr int kMaxQ8Rows = 16;  // the tallest micro-panel q8_add_row_sums takes
void q8_add_row_sums(int mr, int kc, int8_t* a);

}  // namespace sure::kernels::gemm_detail
