#include "apps/suremap/file_formats.h"

#include <stb_image.h>
#include <stb_image_write.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <sstream>

// Debian's libstb.a exports stb_image_write's zlib compressor; its header keeps it in the implementation
// part.
extern "C" unsigned char* stbi_zlib_compress(unsigned char* data, int data_len, int* out_len, int quality);

namespace sure::app {
namespace {

uint32_t Crc32(const unsigned char* p, size_t n, uint32_t crc = 0) {
  static uint32_t table[256];
  static bool init = false;
  if (!init) {
    for (uint32_t i = 0; i < 256; ++i) {
      uint32_t c = i;
      for (int k = 0; k < 8; ++k) c = c & 1 ? 0xEDB88320u ^ (c >> 1) : c >> 1;
      table[i] = c;
    }
    init = true;
  }
  crc = ~crc;
  for (size_t i = 0; i < n; ++i) crc = table[(crc ^ p[i]) & 255] ^ (crc >> 8);
  return ~crc;
}

void PutBe32(std::string* s, uint32_t v) {
  for (int b = 3; b >= 0; --b) s->push_back(static_cast<char>((v >> (8 * b)) & 255));
}

void PngChunk(std::string* out, const char* type, const std::string& data) {
  PutBe32(out, static_cast<uint32_t>(data.size()));
  std::string body(type, 4);
  body += data;
  out->append(body);
  PutBe32(out, Crc32(reinterpret_cast<const unsigned char*>(body.data()), body.size()));
}

void StbAppend(void* ctx, void* data, int size) {
  static_cast<std::string*>(ctx)->append(static_cast<const char*>(data), static_cast<size_t>(size));
}

}  // namespace

Status ReadFile(const std::string& path, std::string* bytes) {
  std::ifstream f(path, std::ios::binary);
  if (!f) return Status::Error("cannot open " + path);
  std::ostringstream ss;
  ss << f.rdbuf();
  *bytes = ss.str();
  return Status::Ok();
}

std::string EncodeTum(const std::vector<double>& stamps, const std::vector<Eigen::Isometry3d>& T) {
  std::string out;
  char line[256];
  for (size_t i = 0; i < T.size(); ++i) {
    const Eigen::Quaterniond q(T[i].linear());
    const Eigen::Vector3d t = T[i].translation();
    const double stamp = i < stamps.size() ? stamps[i] : static_cast<double>(i);
    std::snprintf(line, sizeof line, "%.6f %.9f %.9f %.9f %.9f %.9f %.9f %.9f\n", stamp, t.x(), t.y(), t.z(),
                  q.x(), q.y(), q.z(), q.w());
    out += line;
  }
  return out;
}

std::string EncodeKitti(const std::vector<Eigen::Isometry3d>& T) {
  std::string out;
  char num[40];
  for (const auto& P : T) {
    const Eigen::Matrix4d M = P.matrix();
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 4; ++c) {
        std::snprintf(num, sizeof num, "%.9e%s", M(r, c), r == 2 && c == 3 ? "\n" : " ");
        out += num;
      }
  }
  return out;
}

Status ReadTum(const std::string& path, std::vector<double>* stamps, std::vector<Eigen::Isometry3d>* T) {
  std::string text;
  SURE_RETURN_IF_ERROR(ReadFile(path, &text));
  stamps->clear();
  T->clear();
  std::istringstream in(text);
  std::string line;
  int lineno = 0;
  while (std::getline(in, line)) {
    ++lineno;
    const size_t first = line.find_first_not_of(" \t\r");
    if (first == std::string::npos || line[first] == '#') continue;
    std::istringstream ls(line);
    double v[8];
    int n = 0;
    while (n < 8 && ls >> v[n]) ++n;
    std::string rest;
    if (n != 8 || (ls >> rest))
      return Status::Error(
          strformat("%s:%d: expected 8 numbers (stamp tx ty tz qx qy qz qw)", path.c_str(), lineno));
    for (double x : v)
      if (!std::isfinite(x)) return Status::Error(strformat("%s:%d: non-finite value", path.c_str(), lineno));
    Eigen::Quaterniond q(v[7], v[4], v[5], v[6]);
    if (q.norm() < 1e-6) return Status::Error(strformat("%s:%d: zero quaternion", path.c_str(), lineno));
    Eigen::Isometry3d P = Eigen::Isometry3d::Identity();
    P.linear() = q.normalized().toRotationMatrix();
    P.translation() = Eigen::Vector3d(v[1], v[2], v[3]);
    stamps->push_back(v[0]);
    T->push_back(P);
  }
  if (T->empty()) return Status::Error(path + ": no poses");
  return Status::Ok();
}

std::string EncodePly(const std::vector<Eigen::Vector3f>& points,
                      const std::vector<std::array<uint8_t, 3>>& rgb) {
  std::string out =
      "ply\nformat binary_little_endian 1.0\ncomment written by suremap\nelement vertex " +
      std::to_string(points.size()) +
      "\nproperty float x\nproperty float y\nproperty float z\nproperty uchar red\nproperty uchar "
      "green\nproperty uchar blue\nend_header\n";
  const size_t header = out.size();
  out.resize(header + points.size() * 15);
  char* p = out.data() + header;
  for (size_t i = 0; i < points.size(); ++i, p += 15) {
    std::memcpy(p, points[i].data(), 12);  // x86-64: little-endian floats
    const std::array<uint8_t, 3> c = i < rgb.size() ? rgb[i] : std::array<uint8_t, 3>{200, 200, 200};
    std::memcpy(p + 12, c.data(), 3);
  }
  return out;
}

std::string EncodePng16(int w, int h, const std::vector<uint16_t>& grey) {
  // Filter type 0 per row, big-endian samples.
  std::string raw;
  raw.reserve(static_cast<size_t>(h) * (1 + 2 * w));
  for (int y = 0; y < h; ++y) {
    raw.push_back(0);
    for (int x = 0; x < w; ++x) {
      const uint16_t v = grey[static_cast<size_t>(y) * w + x];
      raw.push_back(static_cast<char>(v >> 8));
      raw.push_back(static_cast<char>(v & 255));
    }
  }
  int zlen = 0;
  unsigned char* z = stbi_zlib_compress(reinterpret_cast<unsigned char*>(raw.data()),
                                        static_cast<int>(raw.size()), &zlen, 6);
  std::string out("\x89PNG\r\n\x1a\n", 8);
  std::string ihdr;
  PutBe32(&ihdr, static_cast<uint32_t>(w));
  PutBe32(&ihdr, static_cast<uint32_t>(h));
  ihdr += std::string("\x10\x00\x00\x00\x00", 5);  // 16 bits, grey, deflate, adaptive filter, no interlace
  PngChunk(&out, "IHDR", ihdr);
  PngChunk(&out, "IDAT", std::string(reinterpret_cast<const char*>(z), static_cast<size_t>(zlen)));
  std::free(z);
  PngChunk(&out, "IEND", "");
  return out;
}

std::string EncodePngRgb(int w, int h, const std::vector<uint8_t>& rgb) {
  std::string out;
  stbi_write_png_to_func(StbAppend, &out, w, h, 3, rgb.data(), 3 * w);
  return out;
}

Status ReadPng16(const std::string& path, int* w, int* h, std::vector<uint16_t>* grey) {
  std::string bytes;
  SURE_RETURN_IF_ERROR(ReadFile(path, &bytes));
  const auto* data = reinterpret_cast<const stbi_uc*>(bytes.data());
  const int len = static_cast<int>(bytes.size());
  int comp = 0;
  if (!stbi_info_from_memory(data, len, w, h, &comp)) return Status::Error(path + ": not a PNG image");
  if (!stbi_is_16_bit_from_memory(data, len)) return Status::Error(path + ": depth PNG must be 16-bit");
  if (comp != 1) return Status::Error(path + ": depth PNG must be single-channel grey");
  stbi_us* px = stbi_load_16_from_memory(data, len, w, h, &comp, 1);
  if (!px) return Status::Error(path + ": cannot decode: " + stbi_failure_reason());
  grey->assign(px, px + static_cast<size_t>(*w) * *h);
  stbi_image_free(px);
  return Status::Ok();
}

std::string EncodePfm(int w, int h, const std::vector<float>& data) {
  std::string out = "Pf\n" + std::to_string(w) + " " + std::to_string(h) + "\n-1.0\n";
  const size_t header = out.size();
  out.resize(header + static_cast<size_t>(w) * h * 4);
  for (int y = 0; y < h; ++y)  // PFM rows run bottom to top
    std::memcpy(out.data() + header + static_cast<size_t>(h - 1 - y) * w * 4,
                data.data() + static_cast<size_t>(y) * w, static_cast<size_t>(w) * 4);
  return out;
}

Status ReadPfm(const std::string& path, int* w, int* h, std::vector<float>* data) {
  std::string bytes;
  SURE_RETURN_IF_ERROR(ReadFile(path, &bytes));
  std::istringstream in(bytes);
  std::string magic;
  double scale = 0;
  if (!(in >> magic) || magic != "Pf") return Status::Error(path + ": not a greyscale PFM (magic 'Pf')");
  if (!(in >> *w >> *h >> scale) || *w <= 0 || *h <= 0 || *w > 65536 || *h > 65536 || scale == 0)
    return Status::Error(path + ": malformed PFM header");
  in.get();  // the single whitespace after the scale
  const size_t offset = static_cast<size_t>(in.tellg());
  const size_t need = static_cast<size_t>(*w) * *h * 4;
  if (bytes.size() < offset + need) return Status::Error(path + ": truncated PFM data");
  if (scale > 0) return Status::Error(path + ": big-endian PFM not supported");
  data->resize(static_cast<size_t>(*w) * *h);
  for (int y = 0; y < *h; ++y)
    std::memcpy(data->data() + static_cast<size_t>(y) * *w,
                bytes.data() + offset + static_cast<size_t>(*h - 1 - y) * *w * 4,
                static_cast<size_t>(*w) * 4);
  return Status::Ok();
}

}  // namespace sure::app
