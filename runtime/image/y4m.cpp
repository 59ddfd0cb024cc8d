#include "runtime/image/y4m.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <string>

namespace sure {

namespace {

bool ParsePositive(std::string_view s, int max, int* out) {
  int v = 0;
  const auto [p, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  if (ec != std::errc() || p != s.data() + s.size() || v < 1 || v > max) return false;
  *out = v;
  return true;
}

// "F30000:1001" / "A1:1": two positive integers around a colon.
bool ParseRatio(std::string_view s, int* num, int* den) {
  const size_t c = s.find(':');
  if (c == std::string_view::npos) return false;
  return ParsePositive(s.substr(0, c), 1 << 30, num) && ParsePositive(s.substr(c + 1), 1 << 30, den);
}

Status ParseColourSpace(std::string_view v, Y4mHeader* h) {
  if (v == "420jpeg" || v == "420mpeg2" || v == "420paldv" || v == "420") {
    h->chroma = Y4mChroma::c420;
  } else if (v == "422") {
    h->chroma = Y4mChroma::c422;
  } else if (v == "444") {
    h->chroma = Y4mChroma::c444;
  } else if (v == "mono") {
    h->chroma = Y4mChroma::mono;
  } else {
    return Status::Error("y4m: colour space C" + std::string(v) +
                         " is not supported (8-bit 420, 422, 444 or mono only; convert with ffmpeg -pix_fmt "
                         "yuv420p)");
  }
  return Status::Ok();
}

// Splits on single spaces; empty tokens (double spaces) are an error in the y4m grammar.
template <class F>
Status ForEachToken(std::string_view line, F f) {
  size_t pos = 0;
  while (pos <= line.size()) {
    size_t end = line.find(' ', pos);
    if (end == std::string_view::npos) end = line.size();
    const std::string_view tok = line.substr(pos, end - pos);
    if (tok.empty()) return Status::Error("y4m: empty parameter (double or trailing space)");
    SURE_RETURN_IF_ERROR(f(tok));
    pos = end + 1;
  }
  return Status::Ok();
}

}  // namespace

int Y4mHeader::chroma_width() const {
  return chroma == Y4mChroma::c444 ? width : chroma == Y4mChroma::mono ? 0 : (width + 1) / 2;
}
int Y4mHeader::chroma_height() const {
  return chroma == Y4mChroma::c420 ? (height + 1) / 2 : chroma == Y4mChroma::mono ? 0 : height;
}
size_t Y4mHeader::frame_bytes() const {
  return static_cast<size_t>(width) * height + 2 * static_cast<size_t>(chroma_width()) * chroma_height();
}

Status parse_y4m_header(std::string_view line, Y4mHeader* out) {
  constexpr std::string_view kMagic = "YUV4MPEG2";
  if (line.size() > kY4mMaxLine) return Status::Error("y4m: header line longer than 4096 bytes");
  if (line.substr(0, kMagic.size()) != kMagic || (line.size() > kMagic.size() && line[kMagic.size()] != ' '))
    return Status::Error("y4m: not a YUV4MPEG2 stream (the header must start with \"YUV4MPEG2 \")");
  if (!line.empty() && line.back() == '\r')
    return Status::Error("y4m: the header line ends in CR (a CRLF line end; y4m lines end in LF only)");
  Y4mHeader h;
  if (line.size() <= kMagic.size() + 1) return Status::Error("y4m: header has no W and H");
  std::string seen;  // the tags given so far: each but X at most once
  SURE_RETURN_IF_ERROR(ForEachToken(line.substr(kMagic.size() + 1), [&](std::string_view t) -> Status {
    const char tag = t[0];
    const std::string_view v = t.substr(1);
    if (tag != 'X' && seen.find(tag) != std::string::npos)
      return Status::Error(std::string("y4m: the header gives ") + tag + " twice");
    seen += tag;
    if (tag == 'W' && !ParsePositive(v, kY4mMaxSide, &h.width))
      return Status::Error("y4m: bad width W" + std::string(v) + " (1 to 16384)");
    if (tag == 'H' && !ParsePositive(v, kY4mMaxSide, &h.height))
      return Status::Error("y4m: bad height H" + std::string(v) + " (1 to 16384)");
    if (tag == 'F' && !ParseRatio(v, &h.fps_num, &h.fps_den))
      return Status::Error("y4m: bad frame rate F" + std::string(v) + " (expected N:D)");
    if (tag == 'C') return ParseColourSpace(v, &h);
    if (tag == 'X' && v.substr(0, 11) == "COLORRANGE=") {
      const std::string_view r = v.substr(11);
      if (r != "FULL" && r != "LIMITED")
        return Status::Error("y4m: bad XCOLORRANGE=" + std::string(r) + " (FULL or LIMITED)");
      h.full_range = r == "FULL";
    }
    return Status::Ok();  // I, A and other X tags: not needed
  }));
  if (h.width == 0 || h.height == 0) return Status::Error("y4m: header lacks W or H");
  *out = h;
  return Status::Ok();
}

Status parse_y4m_frame_line(std::string_view line) {
  if (line.size() > kY4mMaxLine) return Status::Error("y4m: frame header longer than 4096 bytes");
  if (line.substr(0, 5) != "FRAME" || (line.size() > 5 && line[5] != ' '))
    return Status::Error("y4m: expected a FRAME line");
  return Status::Ok();
}

namespace {

// libswscale's fixed-point YUV -> RGB of the unscaled 4:2:0 / 4:2:2 path (yuv2rgb.c coefficient set-up and
// the x86 SIMD arithmetic that ffmpeg runs on these CPUs): every product is the high half of a 16-bit
// multiply (floor(a · b / 65536)) on 3-bit up-shifted samples, no rounding, saturated to 0..255.
struct SwsCoeffs {
  int y_offset, y_coeff, vr, ub, ug, vg;
};

int RoundToInt16(int64_t f) {  // swscale's roundToInt16 (result as a signed 16-bit value)
  const int64_t r = (f + (1 << 15)) >> 16;
  return static_cast<int>(std::clamp<int64_t>(r, -0x7FFF, 0x7FFF));
}

SwsCoeffs SwsBt601(bool full_range) {
  int64_t crv = 104597, cbu = 132201, cgu = -25675, cgv = -53279;  // ff_yuv2rgb_coeffs[SWS_CS_ITU601]
  int64_t cy = 1 << 16, oy = 0;
  if (!full_range) {
    cy = (cy * 255) / 219;
    oy = 16 << 16;
  } else {
    crv = (crv * 224) / 255;
    cbu = (cbu * 224) / 255;
    cgu = (cgu * 224) / 255;
    cgv = (cgv * 224) / 255;
  }
  return {RoundToInt16(oy * 8),     RoundToInt16(cy * 8192),  RoundToInt16(crv * 8192),
          RoundToInt16(cbu * 8192), RoundToInt16(cgu * 8192), RoundToInt16(cgv * 8192)};
}

int MulHi(int a, int b) {
  return (a * b) >> 16;
}  // pmulhw: arithmetic shift = floor
uint8_t Sat(int v) {
  return static_cast<uint8_t>(std::clamp(v, 0, 255));
}

// 4:4:4 goes through swscale's generic scaler, which rounds: the exact BT.601 formula, rounded.
void Rgb444(const Y4mHeader& h, int Y, int U, int V, uint8_t* o) {
  const double ky = h.full_range ? 1.0 : 255.0 / 219.0, kc = h.full_range ? 1.0 : 255.0 / 224.0;
  const double l = ky * (Y - (h.full_range ? 0.0 : 16.0)), u = kc * (U - 128.0), v = kc * (V - 128.0);
  const double kr = 0.299, kb = 0.114, kg = 1.0 - kr - kb;
  const double rgb[3] = {l + 2 * (1 - kr) * v, l - (2 * (1 - kb) * kb * u + 2 * (1 - kr) * kr * v) / kg,
                         l + 2 * (1 - kb) * u};
  for (int c = 0; c < 3; ++c) o[c] = Sat(static_cast<int>(std::lround(rgb[c])));
}

}  // namespace

void y4m_to_rgb(const Y4mHeader& h, const uint8_t* planes, ImageU8* out) {
  const int w = h.width, cw = h.chroma_width();
  out->width = w;
  out->height = h.height;
  out->rgb.resize(static_cast<size_t>(w) * h.height * 3);
  const uint8_t* Y = planes;
  const uint8_t* U = planes + static_cast<size_t>(w) * h.height;
  const uint8_t* V = U + static_cast<size_t>(cw) * h.chroma_height();
  const int sx = h.chroma == Y4mChroma::c444 ? 0 : 1, sy = h.chroma == Y4mChroma::c420 ? 1 : 0;
  const SwsCoeffs k = SwsBt601(h.full_range);
  for (int y = 0; y < h.height; ++y) {
    uint8_t* o = out->rgb.data() + static_cast<size_t>(y) * w * 3;
    for (int x = 0; x < w; ++x, o += 3) {
      const int l = Y[static_cast<size_t>(y) * w + x];
      if (h.chroma == Y4mChroma::mono) {  // grey is passed through (as swscale does, whatever the range)
        o[0] = o[1] = o[2] = static_cast<uint8_t>(l);
        continue;
      }
      const size_t c = static_cast<size_t>(y >> sy) * cw + (x >> sx);
      if (h.chroma == Y4mChroma::c444) {
        Rgb444(h, l, U[c], V[c], o);
        continue;
      }
      const int yy = MulHi(l * 8 - k.y_offset, k.y_coeff), u = U[c] * 8 - 1024, v = V[c] * 8 - 1024;
      o[0] = Sat(yy + MulHi(v, k.vr));
      o[1] = Sat(yy + MulHi(u, k.ug) + MulHi(v, k.vg));
      o[2] = Sat(yy + MulHi(u, k.ub));
    }
  }
}

}  // namespace sure
