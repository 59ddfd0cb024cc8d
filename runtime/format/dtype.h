// Element types of the weights file and their conversions (bit-exact; float → bf16 rounds to nearest even),
// and the q8 blob (int8 blocks with fp32 scales, the layout of the q8 GEMM: kernels/gemm/q8_block.h).
#pragma once

#include <cstdint>
#include <cstring>
#include <string_view>
#include <vector>

namespace sure {

enum class DType : uint8_t { f32 = 0, bf16 = 1, f16 = 2, q8 = 3 };

inline bool dtype_valid(uint8_t v) {
  return v <= 3;
}
// Bytes per element; q8: 1 (its int8 plane; the blob's size is tensor_nbytes, it adds the scales).
inline int dtype_size(DType t) {
  return t == DType::f32 ? 4 : t == DType::q8 ? 1 : 2;
}
inline const char* dtype_name(DType t) {
  return t == DType::f32 ? "f32" : t == DType::bf16 ? "bf16" : t == DType::q8 ? "q8" : "f16";
}
bool dtype_from_name(std::string_view name, DType* out);  // "f32" | "bf16" | "f16" | "q8"

// q8 (docs/weights-format.md): a tensor of rank >= 2 read as a matrix of `rows` = shape[0] and `cols` = the
// product of the other dims (a Linear [out, in], a conv [out, in·kh·kw]); each row is cut into `blocks` of
// 32 values along cols, the last one zero-padded. The blob is the int8 plane [rows, blocks·32] (values in
// [-127, 127], row stride blocks·32), then the fp32 scales [rows, blocks]: value = q · scale, quantised by
// kernels::quantize_q8_block. It is what kernels::PackedMatrix::pack_q8 reads, without an fp32 copy.
struct Q8Layout {
  int64_t rows = 0, cols = 0, blocks = 0;
  int64_t row_stride() const { return blocks * 32; }  // int8 values per row of the plane
  int64_t plane_bytes() const { return rows * row_stride(); }
  int64_t bytes() const { return plane_bytes() + rows * blocks * 4; }
};
Q8Layout q8_layout(const std::vector<int64_t>& shape);  // rank >= 2 (rows = 1, cols = numel below that)
// Bytes of a tensor's blob: numel × dtype_size, or for q8 q8_layout(shape).bytes().
int64_t tensor_nbytes(DType t, const std::vector<int64_t>& shape);
// The q8 blob's values dequantised (q · scale), [rows, cols] row-major.
void q8_to_f32(const void* blob, const Q8Layout& l, float* dst);

inline uint32_t f32_bits(float f) {
  uint32_t u;
  std::memcpy(&u, &f, 4);
  return u;
}
inline float f32_from_bits(uint32_t u) {
  float f;
  std::memcpy(&f, &u, 4);
  return f;
}

inline float bf16_to_f32(uint16_t h) {
  return f32_from_bits(uint32_t{h} << 16);
}
// Round to nearest, ties to even; NaN stays a (quiet) NaN with its sign.
inline uint16_t f32_to_bf16(float f) {
  const uint32_t u = f32_bits(f);
  if ((u & 0x7FFFFFFFu) > 0x7F800000u) return static_cast<uint16_t>((u >> 16) | 0x0040u);
  return static_cast<uint16_t>((u + 0x7FFFu + ((u >> 16) & 1u)) >> 16);
}

float f16_to_f32(uint16_t h);  // exact, including subnormals, inf and NaN
uint16_t f32_to_f16(float f);  // round to nearest even, overflow → inf

// n elements of type t (not q8) at src (unaligned allowed) → fp32.
void convert_to_f32(DType t, const void* src, int64_t n, float* dst);
// Index of the first NaN or ±Inf among n elements of type t (not q8) at src (unaligned allowed), or -1 when
// all are finite.
int64_t first_nonfinite(DType t, const void* src, int64_t n);
// n elements from one dtype to another, neither q8 (a copy when equal; narrowing rounds to nearest even).
void convert_dtype(DType from, const void* src, DType to, void* dst, int64_t n);

}  // namespace sure
