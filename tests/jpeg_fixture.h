// Test images built by the tests themselves: a JPEG carrying an EXIF orientation, as a phone writes one.
#pragma once

#include <stb_image_write.h>

#include <cstdint>
#include <string>
#include <vector>

namespace sure::test {

// A JPEG (quality 95) of the w × h RGB pixels `rgb` whose EXIF orientation (APP1, tag 0x0112, big-endian
// TIFF) is `orientation`, inserted right after SOI.
inline std::string jpeg_with_orientation(int w, int h, const std::vector<uint8_t>& rgb, int orientation) {
  std::string jpg;
  stbi_write_jpg_to_func(
      [](void* ctx, void* data, int size) {
        static_cast<std::string*>(ctx)->append(static_cast<char*>(data), size);
      },
      &jpg, w, h, 3, rgb.data(), 95);
  const std::string tiff = {'M',  'M',  0, 0x2A, 0, 0, 0, 8, 0, 1,
                            0x01, 0x12, 0, 3,    0, 0, 0, 1, 0, static_cast<char>(orientation),
                            0,    0,    0, 0,    0, 0};
  const size_t len = 2 + 6 + tiff.size();
  std::string app1 = {static_cast<char>(0xFF), static_cast<char>(0xE1), static_cast<char>(len >> 8),
                      static_cast<char>(len & 0xFF)};
  app1 += std::string("Exif\0\0", 6) + tiff;
  return jpg.substr(0, 2) + app1 + jpg.substr(2);
}

}  // namespace sure::test
