// The y4m reader's parts (runtime/image/y4m.h): header and frame-line parsing under crafted and truncated
// input, and YUV -> RGB against the installed ffmpeg (`ffmpeg -pix_fmt rgb24`, the conversion docs/streaming.md
// promises) on generated 4:2:0, 4:2:2 and 4:4:4 clips, limited and full range. SKIP without ffmpeg.
#include <doctest/doctest.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "runtime/image/y4m.h"
#include "tests/test_support.h"

namespace fs = std::filesystem;
using namespace sure;

TEST_CASE("y4m: headers as ffmpeg writes them") {
  Y4mHeader h;
  REQUIRE(parse_y4m_header("YUV4MPEG2 W640 H480 F30000:1001 Ip A1:1 C420jpeg XYSCSS=420JPEG", &h).ok());
  CHECK(h.width == 640);
  CHECK(h.height == 480);
  CHECK(h.fps_num == 30000);
  CHECK(h.fps_den == 1001);
  CHECK(h.chroma == Y4mChroma::c420);
  CHECK(!h.full_range);
  CHECK(h.frame_bytes() == 640 * 480 * 3 / 2);
  REQUIRE(parse_y4m_header("YUV4MPEG2 W63 H47 F10:1 Ip A1:1 C444 XYSCSS=444 XCOLORRANGE=FULL", &h).ok());
  CHECK(h.chroma == Y4mChroma::c444);
  CHECK(h.full_range);
  CHECK(h.frame_bytes() == 63 * 47 * 3);
  REQUIRE(parse_y4m_header("YUV4MPEG2 W63 H47 C422 XCOLORRANGE=LIMITED", &h).ok());
  CHECK(h.chroma == Y4mChroma::c422);
  CHECK(!h.full_range);
  CHECK(h.frame_bytes() == 63 * 47 + 2 * 32 * 47);
  REQUIRE(parse_y4m_header("YUV4MPEG2 W5 H3 C420mpeg2", &h).ok());
  CHECK(h.frame_bytes() == 15 + 2 * 3 * 2);  // odd sizes round the chroma planes up
  REQUIRE(parse_y4m_header("YUV4MPEG2 W8 H8 Cmono", &h).ok());
  CHECK(h.frame_bytes() == 64);
  REQUIRE(parse_y4m_header("YUV4MPEG2 W8 H8", &h).ok());  // no C tag: 4:2:0
  CHECK(h.chroma == Y4mChroma::c420);
  CHECK(parse_y4m_frame_line("FRAME").ok());
  CHECK(parse_y4m_frame_line("FRAME Ixyz").ok());
}

TEST_CASE("y4m: malformed headers are refused with a message, never a crash (crafted, truncated, mutated)") {
  const char* bad[] = {"",
                       "YUV4MPEG",
                       "YUV4MPEG2",
                       "YUV4MPEG2 ",
                       "YUV4MPEG2X W8 H8",
                       "YUV4MPEG2 W8",
                       "YUV4MPEG2 H8",
                       "YUV4MPEG2 W0 H8",
                       "YUV4MPEG2 W-8 H8",
                       "YUV4MPEG2 W8 H99999999999999999999",
                       "YUV4MPEG2 W16385 H8",
                       "YUV4MPEG2 Wabc H8",
                       "YUV4MPEG2 W8 H8 C420p10",
                       "YUV4MPEG2 W8 H8 C411",
                       "YUV4MPEG2 W8 H8 C444alpha",
                       "YUV4MPEG2 W8 H8 Cmono16",
                       "YUV4MPEG2 W8 H8 F30",
                       "YUV4MPEG2 W8 H8 F30:0",
                       "YUV4MPEG2 W8 H8 XCOLORRANGE=HALF",
                       "YUV4MPEG2 W8  H8",
                       "YUV4MPEG2 W8 H8 "};
  for (const char* line : bad) {
    CAPTURE(std::string(line));
    Y4mHeader h;
    const Status st = parse_y4m_header(line, &h);
    CHECK(!st.ok());
    CHECK(st.message().rfind("y4m: ", 0) == 0);
  }
  Y4mHeader unused;
  CHECK(!parse_y4m_header("YUV4MPEG2 W8 H8 X" + std::string(5000, 'Y'), &unused).ok());
  CHECK(!parse_y4m_frame_line("FRAMEX").ok());
  CHECK(!parse_y4m_frame_line("YUV4MPEG2 W8 H8").ok());
  CHECK(!parse_y4m_frame_line("").ok());

  // Every prefix of a good header either parses to a valid header or fails cleanly; so does every
  // single-byte mutation (2000 seeded ones). Valid results always describe a sane frame size.
  const std::string good = "YUV4MPEG2 W320 H240 F25:1 Ip A1:1 C444 XYSCSS=444 XCOLORRANGE=FULL";
  std::mt19937 rng(7);
  std::vector<std::string> inputs;
  for (size_t n = 0; n <= good.size(); ++n) inputs.push_back(good.substr(0, n));
  for (int k = 0; k < 2000; ++k) {
    std::string m = good;
    m[rng() % m.size()] = static_cast<char>(rng() & 255);
    inputs.push_back(m);
  }
  int ok = 0;
  for (const std::string& in : inputs) {
    Y4mHeader h;
    if (!parse_y4m_header(in, &h).ok()) continue;
    ++ok;
    CHECK(h.width >= 1);
    CHECK(h.width <= kY4mMaxSide);
    CHECK(h.height >= 1);
    CHECK(h.height <= kY4mMaxSide);
    CHECK(h.frame_bytes() <= static_cast<size_t>(3) * kY4mMaxSide * kY4mMaxSide);
  }
  MESSAGE(ok << " of " << inputs.size() << " crafted headers parse");
  CHECK(ok > 0);
  CHECK(ok < static_cast<int>(inputs.size()));
}

namespace {

bool have_ffmpeg() {
  if (std::system("command -v ffmpeg > /dev/null 2>&1") == 0) return true;
  std::printf("SKIP: ffmpeg not installed (apt-get install ffmpeg): y4m conversion not compared\n");
  return false;
}

// A clip of legal-range samples (limited: Y 16..235, C 16..240): smooth waves plus noise, 3 frames.
std::vector<uint8_t> MakeClip(const Y4mHeader& h, int frames, uint32_t seed) {
  std::mt19937 rng(seed);
  const int lo_y = h.full_range ? 0 : 16, hi_y = h.full_range ? 255 : 235;
  const int lo_c = h.full_range ? 0 : 16, hi_c = h.full_range ? 255 : 240;
  std::vector<uint8_t> out;
  for (int f = 0; f < frames; ++f) {
    const size_t ny = static_cast<size_t>(h.width) * h.height;
    const size_t nc = static_cast<size_t>(h.chroma_width()) * h.chroma_height();
    for (size_t i = 0; i < ny + 2 * nc; ++i) {
      const bool luma = i < ny;
      const int lo = luma ? lo_y : lo_c, hi = luma ? hi_y : hi_c;
      const int v = static_cast<int>(rng() % static_cast<unsigned>(hi - lo + 1)) + lo;
      out.push_back(static_cast<uint8_t>(v));
    }
  }
  return out;
}

}  // namespace

TEST_CASE("y4m: YUV -> RGB matches ffmpeg -pix_fmt rgb24 within 1 level (4:2:0, 4:2:2, 4:4:4; both ranges)") {
  if (!have_ffmpeg()) return;
  const fs::path dir = sure::test::tmp_dir("y4m_ffmpeg");
  const char* headers[] = {"W64 H48 C420jpeg",  "W64 H48 C420jpeg XCOLORRANGE=FULL",
                           "W66 H36 C420mpeg2", "W63 H48 C422",
                           "W64 H48 C444",      "W64 H48 C444 XCOLORRANGE=FULL",
                           "W37 H21 C444",      "W64 H48 Cmono XCOLORRANGE=FULL"};
  uint32_t seed = 1;
  for (const char* tags : headers) {
    CAPTURE(std::string(tags));
    Y4mHeader h;
    const std::string line = std::string("YUV4MPEG2 ") + tags + " F10:1 Ip A1:1";
    REQUIRE(parse_y4m_header(line, &h).ok());
    const int frames = 3;
    const std::vector<uint8_t> planes = MakeClip(h, frames, seed++);
    const fs::path clip = dir / "clip.y4m", rgb = dir / "clip.rgb";
    {
      std::ofstream f(clip, std::ios::binary);
      f << line << "\n";
      for (int k = 0; k < frames; ++k) {
        f << "FRAME\n";
        f.write(reinterpret_cast<const char*>(planes.data() + k * h.frame_bytes()),
                static_cast<std::streamsize>(h.frame_bytes()));
      }
    }
    const std::string cmd = "ffmpeg -nostdin -hide_banner -loglevel error -y -i " + clip.string() +
                            " -pix_fmt rgb24 -f rawvideo " + rgb.string();
    REQUIRE(std::system(cmd.c_str()) == 0);
    std::ifstream f(rgb, std::ios::binary);
    const std::string ref((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
    const size_t per = static_cast<size_t>(h.width) * h.height * 3;
    REQUIRE(ref.size() == per * frames);
    int max_diff = 0;
    size_t exact = 0;
    for (int k = 0; k < frames; ++k) {
      ImageU8 img;
      y4m_to_rgb(h, planes.data() + k * h.frame_bytes(), &img);
      REQUIRE(img.rgb.size() == per);
      for (size_t i = 0; i < per; ++i) {
        const int d = std::abs(static_cast<int>(static_cast<uint8_t>(ref[k * per + i])) - img.rgb[i]);
        max_diff = std::max(max_diff, d);
        exact += d == 0;
      }
    }
    MESSAGE(std::string(tags) << ": max |diff| " << max_diff << ", " << 100.0 * exact / (per * frames)
                              << " % exact");
    CHECK(max_diff <= 1);
  }
}
