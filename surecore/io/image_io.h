// Images: 16-bit greyscale PNG (depth maps; written by a minimal encoder: stored deflate blocks, CRC-32,
// Adler-32, no zlib), image headers, and PFM float maps ("Pf" grey / "PF" RGB, rows bottom to top, negative
// scale = little endian). Writers are atomic. Colour images are not decoded here: the program has one RGB
// reader (runtime/image/image.h, EXIF orientation applied), and surecore takes the pixels from its caller.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "surecore/status.h"

namespace sure::core {

struct Image16 {  // one channel, row-major
  int w = 0, h = 0;
  std::vector<uint16_t> data;
};

struct ImageF {  // channels 1 or 3, interleaved, row-major top to bottom
  int w = 0, h = 0, channels = 1;
  std::vector<float> data;
};

// Every reader refuses an image above this many pixels from its header, before allocating pixel memory.
// Default kDefaultMaxImagePixels (the same as runtime/image/image.h's); the apps' --max-pixels sets both.
constexpr int64_t kDefaultMaxImagePixels = 50'000'000;
void SetMaxImagePixels(int64_t n);
int64_t MaxImagePixels();

// The size of a PNG / JPEG (from its header, as stored: a JPEG's EXIF orientation is not applied) or a PFM,
// the file's pixel limit checked; 16-bit for PNGs of 16-bit samples.
struct ImageInfo {
  int w = 0, h = 0, channels = 0;
  bool bits16 = false;
};
Status ReadImageInfo(const std::string& path, ImageInfo* info);

std::string EncodePng16(const uint16_t* data, int w, int h);
Status WritePng16(const std::string& path, const uint16_t* data, int w, int h);
// Rejects 8-bit and multi-channel files, and (when want_w > 0) a size other than want_w x want_h before
// decoding.
Status ReadPng16(const std::string& path, Image16* out, int want_w = 0, int want_h = 0);

Status WritePfm(const std::string& path, const float* data, int w, int h, int channels);
Status ReadPfm(const std::string& path, ImageF* out);

}  // namespace sure::core
