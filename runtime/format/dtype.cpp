#include "runtime/format/dtype.h"

#include <algorithm>

#include "kernels/gemm/q8_block.h"

namespace sure {

static_assert(kernels::kQ8Block == 32, "the .surew q8 dtype's block is the GEMM's");

bool dtype_from_name(std::string_view name, DType* out) {
  if (name == "f32")
    *out = DType::f32;
  else if (name == "bf16")
    *out = DType::bf16;
  else if (name == "f16")
    *out = DType::f16;
  else if (name == "q8")
    *out = DType::q8;
  else
    return false;
  return true;
}

Q8Layout q8_layout(const std::vector<int64_t>& shape) {
  Q8Layout l;
  l.rows = shape.empty() ? 1 : shape[0];
  l.cols = 1;
  for (size_t d = 1; d < shape.size(); ++d) l.cols *= shape[d];
  l.blocks = (l.cols + kernels::kQ8Block - 1) / kernels::kQ8Block;
  return l;
}

int64_t tensor_nbytes(DType t, const std::vector<int64_t>& shape) {
  if (t == DType::q8) return q8_layout(shape).bytes();
  int64_t n = 1;
  for (int64_t d : shape) n *= d;
  return n * dtype_size(t);
}

void q8_to_f32(const void* blob, const Q8Layout& l, float* dst) {
  const auto* q = static_cast<const int8_t*>(blob);
  const auto* sb = static_cast<const unsigned char*>(blob) + l.plane_bytes();
  for (int64_t r = 0; r < l.rows; ++r)
    for (int64_t c = 0; c < l.cols; ++c) {
      float s;
      std::memcpy(&s, sb + 4 * (r * l.blocks + c / kernels::kQ8Block), 4);
      dst[r * l.cols + c] = float(std::max<int8_t>(q[r * l.row_stride() + c], -127)) * s;  // as pack_q8
    }
}

float f16_to_f32(uint16_t h) {
  const uint32_t sign = uint32_t{h & 0x8000u} << 16;
  const uint32_t exp = (h >> 10) & 0x1F, man = h & 0x3FF;
  if (exp == 0x1F) return f32_from_bits(sign | 0x7F800000u | (man << 13));
  if (exp != 0) return f32_from_bits(sign | ((exp + 112) << 23) | (man << 13));
  if (man == 0) return f32_from_bits(sign);
  // Subnormal: value = man * 2^-24, exact in fp32.
  const float v = static_cast<float>(man) * (1.0f / 16777216.0f);
  return sign ? -v : v;
}

uint16_t f32_to_f16(float f) {
  const uint32_t u = f32_bits(f);
  const uint16_t sign = static_cast<uint16_t>((u >> 16) & 0x8000u);
  const uint32_t a = u & 0x7FFFFFFFu;
  if (a > 0x7F800000u) return sign | 0x7E00u;   // NaN
  if (a >= 0x477FF000u) return sign | 0x7C00u;  // rounds to ≥ 65520: inf
  if (a < 0x38800000u) {                        // below the smallest normal half (2^-14)
    if (a < 0x33000000u) return sign;           // < 2^-25: rounds to 0
    const uint32_t e = a >> 23, m = (a & 0x7FFFFFu) | 0x800000u;
    const uint32_t shift = 126 - e;  // 14..24 (value = m * 2^(e-150), unit 2^-24)
    const uint32_t q = m >> shift, rem = m & ((1u << shift) - 1), half = 1u << (shift - 1);
    const uint32_t r = q + (rem > half || (rem == half && (q & 1u)));
    return sign | static_cast<uint16_t>(r);
  }
  const uint32_t r = a + 0xFFFu + ((a >> 13) & 1u) - (112u << 23);
  return sign | static_cast<uint16_t>(r >> 13);
}

void convert_to_f32(DType t, const void* src, int64_t n, float* dst) {
  const auto* b = static_cast<const unsigned char*>(src);
  if (t == DType::f32) {
    std::memcpy(dst, src, static_cast<size_t>(n) * 4);
    return;
  }
  for (int64_t i = 0; i < n; ++i) {
    uint16_t h;
    std::memcpy(&h, b + 2 * i, 2);
    dst[i] = t == DType::bf16 ? bf16_to_f32(h) : f16_to_f32(h);
  }
}

void convert_dtype(DType from, const void* src, DType to, void* dst, int64_t n) {
  if (from == to) {
    std::memcpy(dst, src, static_cast<size_t>(n) * dtype_size(from));
    return;
  }
  const auto* s = static_cast<const unsigned char*>(src);
  auto* d = static_cast<unsigned char*>(dst);
  for (int64_t i = 0; i < n; ++i) {
    float f;
    if (from == DType::f32) {
      std::memcpy(&f, s + 4 * i, 4);
    } else {
      uint16_t h;
      std::memcpy(&h, s + 2 * i, 2);
      f = from == DType::bf16 ? bf16_to_f32(h) : f16_to_f32(h);
    }
    if (to == DType::f32) {
      std::memcpy(d + 4 * i, &f, 4);
    } else {
      const uint16_t h = to == DType::bf16 ? f32_to_bf16(f) : f32_to_f16(f);
      std::memcpy(d + 2 * i, &h, 2);
    }
  }
}

int64_t first_nonfinite(DType t, const void* src, int64_t n) {
  const auto* b = static_cast<const uint8_t*>(src);
  for (int64_t i = 0; i < n; ++i) {
    if (t == DType::f32) {
      uint32_t u;
      std::memcpy(&u, b + 4 * i, 4);
      if ((u & 0x7F800000u) == 0x7F800000u) return i;
      continue;
    }
    uint16_t h;
    std::memcpy(&h, b + 2 * i, 2);
    const uint16_t exp = t == DType::bf16 ? 0x7F80u : 0x7C00u;  // an all-ones exponent: inf or NaN
    if ((h & exp) == exp) return i;
  }
  return -1;
}

}  // namespace sure
