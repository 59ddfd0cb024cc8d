// YUV4MPEG2 (y4m), the raw video format of ffmpeg's `-f yuv4mpegpipe`: a header line, then per frame a
// "FRAME" line and the planes Y, U, V (8-bit, planar). Supported: 4:2:0 (C420jpeg, C420mpeg2, C420paldv,
// C420, or no C tag), 4:2:2 (C422), 4:4:4 (C444) and grey (Cmono); XCOLORRANGE=FULL|LIMITED (absent:
// limited, as ffmpeg reads it). Other tags (F frame rate, I interlacing, A aspect, X...) are read or
// skipped; higher bit depths (C420p10, ...), C411 and C444alpha are refused with a message naming the tag.
//
// YUV -> RGB is what `ffmpeg -i IN.y4m -pix_fmt rgb24` gives (libswscale, default flags): BT.601
// coefficients (y4m carries no matrix), limited or full range from XCOLORRANGE, the chroma of 4:2:0 / 4:2:2
// replicated over its 2 × 2 / 2 × 1 pixels (swscale's unscaled YUV -> RGB path), rounded in swscale's
// fixed-point arithmetic. tests/runtime/test_y4m.cpp compares it with the installed ffmpeg.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string_view>

#include "runtime/format/status.h"
#include "runtime/image/image.h"

namespace sure {

enum class Y4mChroma { c420, c422, c444, mono };

struct Y4mHeader {
  int width = 0, height = 0;
  int fps_num = 0, fps_den = 0;  // F tag (0/0 when absent)
  Y4mChroma chroma = Y4mChroma::c420;
  bool full_range = false;  // XCOLORRANGE=FULL
  int chroma_width() const;
  int chroma_height() const;
  size_t frame_bytes() const;  // the planes of one frame
};

constexpr size_t kY4mMaxLine = 4096;  // longest header / frame line accepted
constexpr int kY4mMaxSide = 16384;    // W and H at most

// The stream header line, without its '\n'. Errors name the tag and what was expected.
Status parse_y4m_header(std::string_view line, Y4mHeader* out);
// A frame line, without its '\n': "FRAME" and optional parameters.
Status parse_y4m_frame_line(std::string_view line);
// One frame's planes (h.frame_bytes() bytes) as 8-bit RGB.
void y4m_to_rgb(const Y4mHeader& h, const uint8_t* planes, ImageU8* out);

}  // namespace sure
