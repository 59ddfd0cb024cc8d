// Image decoding with stb_image (implementation linked from libstb.a).
#include "runtime/image/image.h"

#include <atomic>
#include <cstring>

#include "runtime/format/mapped_file.h"

// stb_image's implementation comes from Debian's libstb.a (linked by CMake target sure_stb); never define it
// here.
#define STBI_ONLY_JPEG
#define STBI_ONLY_PNG
#define STBI_NO_STDIO
#define STBI_FAILURE_USERMSG
#include <stb_image.h>

namespace sure {
namespace {

// Pillow's ImagingAlphaComposite (src over an opaque white dst), 7 extra precision bits, rounded divisions.
inline uint8_t composite_over_white(uint32_t c, uint32_t a) {
  constexpr uint32_t kBits = 7;
  const uint32_t blend = 255u * (255u - a);
  const uint32_t outa255 = a * 255u + blend;
  const uint32_t coef1 = a * 255u * 255u * (1u << kBits) / outa255;
  const uint32_t coef2 = 255u * (1u << kBits) - coef1;
  const uint32_t tmp = c * coef1 + 255u * coef2 + (0x80u << kBits);
  return uint8_t(((((tmp >> 8) + tmp) >> 8)) >> kBits);
}

uint32_t read_u16(const uint8_t* p, bool le) {
  return le ? (p[0] | p[1] << 8) : (p[0] << 8 | p[1]);
}
uint32_t read_u32(const uint8_t* p, bool le) {
  return le ? (uint32_t(p[0]) | uint32_t(p[1]) << 8 | uint32_t(p[2]) << 16 | uint32_t(p[3]) << 24)
            : (uint32_t(p[0]) << 24 | uint32_t(p[1]) << 16 | uint32_t(p[2]) << 8 | uint32_t(p[3]));
}

// Orientation tag in a TIFF block (the APP1 payload after "Exif\0\0"); 1 if absent or malformed.
int tiff_orientation(const uint8_t* t, size_t n) {
  if (n < 8) return 1;
  bool le;
  if (t[0] == 'I' && t[1] == 'I')
    le = true;
  else if (t[0] == 'M' && t[1] == 'M')
    le = false;
  else
    return 1;
  if (read_u16(t + 2, le) != 42) return 1;
  const uint32_t ifd = read_u32(t + 4, le);
  if (ifd + 2 > n) return 1;
  const uint32_t count = read_u16(t + ifd, le);
  for (uint32_t i = 0; i < count; ++i) {
    const size_t e = ifd + 2 + size_t(i) * 12;
    if (e + 12 > n) return 1;
    if (read_u16(t + e, le) == 0x0112) {
      const uint32_t type = read_u16(t + e + 2, le);
      if (type != 3) return 1;  // SHORT
      const uint32_t v = read_u16(t + e + 8, le);
      return (v >= 1 && v <= 8) ? int(v) : 1;
    }
  }
  return 1;
}

std::atomic<int64_t> g_max_pixels{kDefaultMaxImagePixels};

}  // namespace

void set_max_image_pixels(int64_t n) {
  g_max_pixels.store(n);
}

int64_t max_image_pixels() {
  return g_max_pixels.load();
}

int jpeg_exif_orientation(const uint8_t* d, size_t n) {
  if (n < 4 || d[0] != 0xFF || d[1] != 0xD8) return 1;
  size_t p = 2;
  while (p + 4 <= n) {
    if (d[p] != 0xFF) return 1;
    const uint8_t marker = d[p + 1];
    if (marker == 0xFF) {  // fill byte
      ++p;
      continue;
    }
    if (marker == 0xDA || marker == 0xD9) return 1;  // start of scan / end: no more metadata
    const size_t len = read_u16(d + p + 2, false);
    if (len < 2 || p + 2 + len > n) return 1;
    const uint8_t* seg = d + p + 4;
    const size_t seg_n = len - 2;
    if (marker == 0xE1 && seg_n >= 6 && std::memcmp(seg, "Exif\0\0", 6) == 0)
      return tiff_orientation(seg + 6, seg_n - 6);
    p += 2 + len;
  }
  return 1;
}

void apply_exif_orientation(int o, ImageU8* img) {
  if (o <= 1 || o > 8) return;
  const int w = img->width, h = img->height;
  const bool swap = o >= 5;
  const int ow = swap ? h : w, oh = swap ? w : h;
  std::vector<uint8_t> out(size_t(ow) * oh * 3);
  for (int y = 0; y < oh; ++y) {
    for (int x = 0; x < ow; ++x) {
      int sx = x, sy = y;  // source pixel of output (x, y)
      switch (o) {
        case 2:
          sx = w - 1 - x;
          break;  // FLIP_LEFT_RIGHT
        case 3:
          sx = w - 1 - x;
          sy = h - 1 - y;
          break;  // ROTATE_180
        case 4:
          sy = h - 1 - y;
          break;  // FLIP_TOP_BOTTOM
        case 5:
          sx = y;
          sy = x;
          break;  // TRANSPOSE
        case 6:
          sx = y;
          sy = h - 1 - x;
          break;  // ROTATE_270 (90° clockwise)
        case 7:
          sx = w - 1 - y;
          sy = h - 1 - x;
          break;  // TRANSVERSE
        case 8:
          sx = w - 1 - y;
          sy = x;
          break;  // ROTATE_90 (90° counter-clockwise)
      }
      std::memcpy(&out[(size_t(y) * ow + x) * 3], img->pixel(sx, sy), 3);
    }
  }
  img->width = ow;
  img->height = oh;
  img->rgb = std::move(out);
}

// Why stbi_info refused data: it tries every format, so its own reason is the last format's ("unknown image
// type"). Bytes that claim PNG or JPEG are loaded as that format, which fails on the same header check with
// its own reason (a 20000x20000 PNG: "too large"). "" when the bytes claim neither.
std::string header_failure(const uint8_t* data, size_t size) {
  const bool png = size >= 8 && std::memcmp(data, "\x89PNG\r\n\x1a\n", 8) == 0;
  const bool jpeg = size >= 2 && data[0] == 0xFF && data[1] == 0xD8;
  if (!png && !jpeg) return "";
  int w = 0, h = 0, n = 0;
  if (stbi_uc* px = stbi_load_from_memory(data, int(size), &w, &h, &n, 0)) {
    stbi_image_free(px);
    return "";
  }
  return strformat("%s header refused by the decoder: %s", png ? "PNG" : "JPEG",
                   printable(stbi_failure_reason()).c_str());
}

Status decode_image(const uint8_t* data, size_t size, std::string_view name, ImageU8* out) {
  if (size == 0) return Status::Error(strformat("image '%.*s': empty file", int(name.size()), name.data()));
  if (size > size_t(INT32_MAX))
    return Status::Error(strformat("image '%.*s': file too large", int(name.size()), name.data()));
  int w = 0, h = 0, n = 0;
  if (!stbi_info_from_memory(data, int(size), &w, &h, &n)) {
    const std::string why = header_failure(data, size);
    if (!why.empty())
      return Status::Error(strformat("image '%.*s': %s", int(name.size()), name.data(), why.c_str()));
    return Status::Error(strformat("image '%.*s': not a JPEG or PNG image", int(name.size()), name.data()));
  }
  if (int64_t(w) * h > max_image_pixels())
    return Status::Error(strformat("image '%.*s': %dx%d is more than %lld pixels (--max-pixels)",
                                   int(name.size()), name.data(), w, h,
                                   static_cast<long long>(max_image_pixels())));
  stbi_uc* px = stbi_load_from_memory(data, int(size), &w, &h, &n, 0);
  if (!px) {
    return Status::Error(strformat("image '%.*s': cannot decode as JPEG or PNG (%s)", int(name.size()),
                                   name.data(), printable(stbi_failure_reason()).c_str()));
  }
  ImageU8 img;
  img.width = w;
  img.height = h;
  img.rgb.resize(size_t(w) * h * 3);
  const size_t count = size_t(w) * h;
  for (size_t i = 0; i < count; ++i) {
    const stbi_uc* s = px + i * n;
    uint8_t* d = &img.rgb[i * 3];
    switch (n) {
      case 1:  // L -> RGB
      case 2:  // LA -> RGB drops alpha (PIL convert)
        d[0] = d[1] = d[2] = s[0];
        break;
      case 3:
        d[0] = s[0], d[1] = s[1], d[2] = s[2];
        break;
      default:            // RGBA over white
        if (s[3] == 0) {  // Pillow copies dst
          d[0] = d[1] = d[2] = 255;
        } else {
          for (int c = 0; c < 3; ++c) d[c] = composite_over_white(s[c], s[3]);
        }
    }
  }
  stbi_image_free(px);
  apply_exif_orientation(jpeg_exif_orientation(data, size), &img);
  *out = std::move(img);
  return Status::Ok();
}

Status load_image(const std::string& path, ImageU8* out) {
  std::string bytes;
  if (Status st = read_small_file(path, uint64_t{1} << 30, &bytes); !st.ok())
    return Status::Error("image " + st.message());
  return decode_image(reinterpret_cast<const uint8_t*>(bytes.data()), bytes.size(), path, out);
}

}  // namespace sure
