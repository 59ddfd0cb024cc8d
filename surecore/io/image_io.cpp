#include "surecore/io/image_io.h"

#include <stb_image.h>
#include <unistd.h>

#include <array>
#include <atomic>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <memory>

#include "surecore/io/atomic_file.h"

namespace sure::core {
namespace {

uint32_t crc32(const uint8_t* p, size_t n, uint32_t crc = 0) {
  static const std::array<uint32_t, 256> table = [] {
    std::array<uint32_t, 256> t{};
    for (uint32_t i = 0; i < 256; ++i) {
      uint32_t c = i;
      for (int k = 0; k < 8; ++k) c = (c & 1) ? 0xEDB88320u ^ (c >> 1) : c >> 1;
      t[i] = c;
    }
    return t;
  }();
  crc = ~crc;
  for (size_t i = 0; i < n; ++i) crc = table[(crc ^ p[i]) & 0xFF] ^ (crc >> 8);
  return ~crc;
}

uint32_t adler32(const uint8_t* p, size_t n) {
  uint32_t a = 1, b = 0;
  for (size_t i = 0; i < n; ++i) {
    a = (a + p[i]) % 65521u;
    b = (b + a) % 65521u;
  }
  return (b << 16) | a;
}

void put_be32(std::string* s, uint32_t v) {
  for (int k = 3; k >= 0; --k) s->push_back(char((v >> (8 * k)) & 0xFF));
}

void put_chunk(std::string* png, const char type[4], const std::string& data) {
  put_be32(png, uint32_t(data.size()));
  std::string body(type, 4);
  body += data;
  png->append(body);
  put_be32(png, crc32(reinterpret_cast<const uint8_t*>(body.data()), body.size()));
}

std::atomic<int64_t> g_max_pixels{kDefaultMaxImagePixels};

Status CheckPixels(const std::string& path, int w, int h) {
  if (int64_t(w) * h > MaxImagePixels())
    return Status::Error(strformat("'%s': %dx%d is more than %lld pixels (--max-pixels)", path.c_str(), w, h,
                                   static_cast<long long>(MaxImagePixels())));
  return Status::Ok();
}

// Why stbi_info refused bytes: it tries every format, so its reason is the last format's ("unknown image
// type"). Bytes that claim PNG or JPEG are loaded as that format, which fails on the same header check with
// its own reason (a 20000x20000 RGB PNG: "too large"); runtime/image does the same for the model's frames.
std::string HeaderFailure(const std::string& bytes) {
  const auto* p = reinterpret_cast<const stbi_uc*>(bytes.data());
  const bool png = bytes.rfind("\x89PNG\r\n\x1a\n", 0) == 0, jpeg = bytes.rfind("\xFF\xD8", 0) == 0;
  if (!png && !jpeg) return "unknown image type";
  int w = 0, h = 0, n = 0;
  if (stbi_uc* px = stbi_load_from_memory(p, int(bytes.size()), &w, &h, &n, 0)) {
    stbi_image_free(px);
    return "unknown image type";
  }
  return strformat("%s header refused by the decoder: %s", png ? "PNG" : "JPEG",
                   Printable(stbi_failure_reason()).c_str());
}

// The header of an in-memory PNG / JPEG, its pixel limit checked.
Status StbInfo(const std::string& path, const std::string& bytes, ImageInfo* info) {
  const auto* p = reinterpret_cast<const stbi_uc*>(bytes.data());
  if (bytes.size() > size_t(INT32_MAX)) return Status::Error(strformat("'%s': file too large", path.c_str()));
  const int n = int(bytes.size());
  if (!stbi_info_from_memory(p, n, &info->w, &info->h, &info->channels))
    return Status::Error(
        strformat("'%s' is not a readable image: %s", path.c_str(), HeaderFailure(bytes).c_str()));
  info->bits16 = stbi_is_16_bit_from_memory(p, n);
  return CheckPixels(path, info->w, info->h);
}

}  // namespace

void SetMaxImagePixels(int64_t n) {
  g_max_pixels.store(n);
}

int64_t MaxImagePixels() {
  return g_max_pixels.load();
}

// PNG: signature, IHDR (16-bit greyscale), one IDAT holding a zlib stream of stored (uncompressed) deflate
// blocks of at most 65535 bytes over the filtered scanlines (filter byte 0, big-endian samples), IEND.
std::string EncodePng16(const uint16_t* data, int w, int h) {
  std::string raw;
  raw.reserve(size_t(h) * (1 + 2 * size_t(w)));
  for (int y = 0; y < h; ++y) {
    raw.push_back('\0');
    for (int x = 0; x < w; ++x) {
      const uint16_t v = data[size_t(y) * w + x];
      raw.push_back(char(v >> 8));
      raw.push_back(char(v & 0xFF));
    }
  }
  std::string z = {char(0x78),
                   char(0x01)};  // CMF/FLG: deflate, 32K window, no dictionary, (CMF·256+FLG) % 31 = 0
  size_t pos = 0;
  do {
    const size_t n = std::min<size_t>(65535, raw.size() - pos);
    const bool final = pos + n == raw.size();
    z.push_back(final ? char(1) : char(0));  // BFINAL, BTYPE = 00 (stored)
    z.push_back(char(n & 0xFF));
    z.push_back(char(n >> 8));
    z.push_back(char(~n & 0xFF));
    z.push_back(char((~n >> 8) & 0xFF));
    z.append(raw, pos, n);
    pos += n;
  } while (pos < raw.size());
  put_be32(&z, adler32(reinterpret_cast<const uint8_t*>(raw.data()), raw.size()));

  std::string png = "\x89PNG\r\n\x1a\n";
  std::string ihdr;
  put_be32(&ihdr, uint32_t(w));
  put_be32(&ihdr, uint32_t(h));
  ihdr += std::string{char(16), char(0), char(0), char(0),
                      char(0)};  // depth 16, grey, deflate, filter 0, no interlace
  put_chunk(&png, "IHDR", ihdr);
  put_chunk(&png, "IDAT", z);
  put_chunk(&png, "IEND", "");
  return png;
}

Status WritePng16(const std::string& path, const uint16_t* data, int w, int h) {
  if (w <= 0 || h <= 0 || !data)
    return Status::Error(strformat("PNG '%s': empty image %dx%d", path.c_str(), w, h));
  return WriteFileAtomic(path, EncodePng16(data, w, h));
}

Status ReadPng16(const std::string& path, Image16* out, int want_w, int want_h) {
  std::string bytes;
  SURE_CORE_RETURN_IF_ERROR(ReadFileToString(path, &bytes));
  ImageInfo info;
  SURE_CORE_RETURN_IF_ERROR(StbInfo(path, bytes, &info));
  int w = info.w, h = info.h, c = info.channels;
  if (!info.bits16 || c != 1)
    return Status::Error(strformat("'%s': expected a 16-bit single-channel PNG, got %d channel(s) of %s",
                                   path.c_str(), c, info.bits16 ? "16 bit" : "8 bit"));
  if (want_w > 0 && (w != want_w || h != want_h))
    return Status::Error(strformat("%s is %dx%d, expected %dx%d", path.c_str(), w, h, want_w, want_h));
  const auto* p = reinterpret_cast<const stbi_uc*>(bytes.data());
  const int n = int(bytes.size());
  std::unique_ptr<stbi_us, void (*)(void*)> pix(stbi_load_16_from_memory(p, n, &w, &h, &c, 1),
                                                stbi_image_free);
  if (!pix)
    return Status::Error(
        strformat("cannot decode '%s': %s", path.c_str(), Printable(stbi_failure_reason()).c_str()));
  out->w = w;
  out->h = h;
  out->data.assign(pix.get(), pix.get() + size_t(w) * h);
  return Status::Ok();
}

Status WritePfm(const std::string& path, const float* data, int w, int h, int channels) {
  if (channels != 1 && channels != 3)
    return Status::Error(strformat("PFM '%s': %d channels (expected 1 or 3)", path.c_str(), channels));
  if (w <= 0 || h <= 0 || !data)
    return Status::Error(strformat("PFM '%s': empty image %dx%d", path.c_str(), w, h));
  std::string out = strformat("%s\n%d %d\n-1.0\n", channels == 1 ? "Pf" : "PF", w, h);
  const size_t row = size_t(w) * channels;
  for (int y = h - 1; y >= 0; --y)  // bottom to top, little endian (x86)
    out.append(reinterpret_cast<const char*>(data + size_t(y) * row), row * sizeof(float));
  return WriteFileAtomic(path, out);
}

// A PFM header: three whitespace-separated tokens after the magic, then exactly one whitespace byte; *pos is
// where the data starts.
static Status ParsePfmHeader(const std::string& path, const std::string& bytes, ImageInfo* info,
                             double* scale_out, size_t* pos_out) {
  // Header: three whitespace-separated tokens after the magic, then exactly one whitespace byte.
  size_t pos = 0;
  auto token = [&]() {
    while (pos < bytes.size() && std::isspace(static_cast<unsigned char>(bytes[pos]))) ++pos;
    const size_t b = pos;
    while (pos < bytes.size() && !std::isspace(static_cast<unsigned char>(bytes[pos]))) ++pos;
    return bytes.substr(b, pos - b);
  };
  const std::string magic = token(), ws = token(), hs = token(), ss = token();
  if (magic != "Pf" && magic != "PF")
    return Status::Error(strformat("'%s' is not a PFM file (magic '%s', expected Pf or PF)", path.c_str(),
                                   magic.substr(0, 8).c_str()));
  char* e1;
  char* e2;
  char* e3;
  const long w = std::strtol(ws.c_str(), &e1, 10), h = std::strtol(hs.c_str(), &e2, 10);
  const double scale = std::strtod(ss.c_str(), &e3);
  if (*e1 || *e2 || *e3 || w <= 0 || h <= 0 || w > (1 << 16) || h > (1 << 16) || scale == 0 ||
      !std::isfinite(scale))
    return Status::Error(strformat("'%s': bad PFM header (size '%s x %s', scale '%s')", path.c_str(),
                                   ws.c_str(), hs.c_str(), ss.c_str()));
  ++pos;  // the single whitespace byte after the scale
  info->w = int(w);
  info->h = int(h);
  info->channels = magic == "PF" ? 3 : 1;
  *scale_out = scale;
  *pos_out = pos;
  return CheckPixels(path, info->w, info->h);
}

Status ReadPfm(const std::string& path, ImageF* out) {
  std::string bytes;
  SURE_CORE_RETURN_IF_ERROR(ReadFileToString(path, &bytes));
  ImageInfo info;
  double scale = 0;
  size_t pos = 0;
  SURE_CORE_RETURN_IF_ERROR(ParsePfmHeader(path, bytes, &info, &scale, &pos));
  const long w = info.w, h = info.h;
  const int channels = info.channels;
  const size_t row = size_t(w) * channels, need = row * size_t(h) * sizeof(float);
  if (bytes.size() != pos + need)
    return Status::Error(strformat("'%s': %s PFM (%zu data bytes, expected %zu)", path.c_str(),
                                   bytes.size() < pos + need ? "truncated" : "trailing bytes after the",
                                   bytes.size() - std::min(bytes.size(), pos), need));
  out->w = int(w);
  out->h = int(h);
  out->channels = channels;
  out->data.resize(row * size_t(h));
  const bool swap = scale > 0;  // big endian file
  for (long y = 0; y < h; ++y) {
    const char* src = bytes.data() + pos + size_t(h - 1 - y) * row * sizeof(float);
    float* dst = out->data.data() + size_t(y) * row;
    std::memcpy(dst, src, row * sizeof(float));
    if (swap)
      for (size_t k = 0; k < row; ++k) {
        uint32_t v;
        std::memcpy(&v, dst + k, 4);
        v = __builtin_bswap32(v);
        std::memcpy(dst + k, &v, 4);
      }
  }
  return Status::Ok();
}

Status ReadImageInfo(const std::string& path, ImageInfo* info) {
  // The header is at the start: read 256 KiB (JPEG metadata segments may come first), all of it if that was
  // not enough.
  int fd = -1;
  uint64_t size = 0;
  SURE_CORE_RETURN_IF_ERROR(OpenRegularFile(path, &fd, &size));
  std::string bytes;
  const Status read = ReadPrefix(fd, path, 256 << 10, &bytes);
  ::close(fd);
  SURE_CORE_RETURN_IF_ERROR(read);
  const bool more = size > bytes.size();
  if (bytes.size() >= 2 && bytes[0] == 'P' && (bytes[1] == 'f' || bytes[1] == 'F')) {
    double scale;
    size_t pos;
    SURE_CORE_RETURN_IF_ERROR(ParsePfmHeader(path, bytes, info, &scale, &pos));
    return Status::Ok();
  }
  if (StbInfo(path, bytes, info).ok() || !more) return StbInfo(path, bytes, info);
  SURE_CORE_RETURN_IF_ERROR(ReadFileToString(path, &bytes));
  return StbInfo(path, bytes, info);
}

}  // namespace sure::core
