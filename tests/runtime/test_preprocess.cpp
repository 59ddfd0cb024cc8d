// Preprocessing against the official loader's output on the golden case (lingbot-tiny-a/preproc):
//   input_decoded.png (PIL's JPEG pixels) -> crop mode 518 -> must equal expected_518.png bit-exactly;
//   input.jpg (our stb decoder) -> crop mode 518 -> only the JPEG decoder's difference remains (reported).
#include <doctest/doctest.h>
#include <stb_image_write.h>

#include <cmath>
#include <cstdio>
#include <vector>

#include "runtime/image/image.h"
#include "runtime/image/preprocess.h"
#include "tests/jpeg_fixture.h"
#include "tests/test_support.h"

using namespace sure;

namespace {
const char* kPre = "golden/lingbot-tiny-a/preproc";
}

TEST_CASE("preprocess: crop-mode sizes follow load_fn.py (round half to even, centre crop)") {
  PreprocessOptions o;
  int w = 0, rh = 0, h = 0;
  REQUIRE(crop_mode_size(640, 480, o, &w, &rh, &h).ok());
  CHECK(w == 518);
  CHECK(rh == 392);  // round(480·518/640/14) = round(27.75) = 28
  CHECK(h == 392);
  o.width = 224;
  REQUIRE(crop_mode_size(640, 480, o, &w, &rh, &h).ok());
  CHECK(rh == 168);
  // Portrait: resized taller than W, then centre-cropped to W.
  o.width = 518;
  REQUIRE(crop_mode_size(480, 640, o, &w, &rh, &h).ok());
  CHECK(rh == 686);  // round(640·518/480/14) = round(49.33) = 49 -> 686
  CHECK(h == 518);
  // A tie: h·W/w/14 = 2.5 exactly -> 2 (even), 3.5 -> 4.
  o.width = 28;
  REQUIRE(crop_mode_size(56, 70, o, &w, &rh, &h).ok());  // 70·0.5/14 = 2.5
  CHECK(rh == 28);
  REQUIRE(crop_mode_size(56, 98, o, &w, &rh, &h).ok());  // 98·0.5/14 = 3.5
  CHECK(rh == 56);
  CHECK_FALSE(crop_mode_size(0, 10, o, &w, &rh, &h).ok());
  CHECK_FALSE(crop_mode_size(1000, 10, o, &w, &rh, &h).ok());  // height rounds to 0 patches
  o.width = 500;                                               // not a multiple of 14
  CHECK_FALSE(crop_mode_size(640, 480, o, &w, &rh, &h).ok());
}

TEST_CASE("preprocess: centre crop keeps the middle rows") {
  ImageU8 img;
  img.width = 28;
  img.height = 56;
  img.rgb.resize(28 * 56 * 3);
  for (int y = 0; y < 56; ++y)
    for (int x = 0; x < 28; ++x)
      for (int c = 0; c < 3; ++c) img.rgb[(y * 28 + x) * 3 + c] = uint8_t(y * 4 + c);
  PreprocessOptions o;
  o.width = 28;  // unchanged width -> resized height 56 (identity), crop rows [14, 42)
  ImageU8 out;
  REQUIRE(preprocess_crop(img, o, &out).ok());
  REQUIRE(out.width == 28);
  REQUIRE(out.height == 28);
  CHECK(out.pixel(0, 0)[0] == 14 * 4);
  CHECK(out.pixel(27, 27)[2] == 41 * 4 + 2);
}

TEST_CASE("preprocess: stream rejects a frame of another size unless resizing is asked for") {
  ImageU8 a, b;
  a.width = 56, a.height = 42, a.rgb.assign(56 * 42 * 3, 100);
  b.width = 60, b.height = 42, b.rgb.assign(60 * 42 * 3, 100);
  PreprocessOptions o;
  o.width = 28;
  StreamPreprocessor s(o);
  ImageU8 out;
  REQUIRE(s.process(a, "a.png", &out).ok());
  CHECK(out.width == 28);
  CHECK(out.height == 28);  // 42·(28/56)/14 = 1.5 -> 2 (even) -> 28
  Status st = s.process(b, "b.png", &out);
  CHECK_FALSE(st.ok());
  CHECK(st.message().find("b.png") != std::string::npos);
  o.allow_resize = true;
  StreamPreprocessor r(o);
  REQUIRE(r.process(a, "a.png", &out).ok());
  REQUIRE(r.process(b, "b.png", &out).ok());
  CHECK(out.width == r.width());
  CHECK(out.height == r.height());
}

TEST_CASE("image: errors name the file") {
  ImageU8 img;
  Status st = load_image("/nonexistent/frame.jpg", &img);
  CHECK_FALSE(st.ok());
  CHECK(st.message().find("/nonexistent/frame.jpg") != std::string::npos);
  const uint8_t junk[16] = {1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16};
  st = decode_image(junk, sizeof junk, "junk.png", &img);
  CHECK_FALSE(st.ok());
  CHECK(st.message().find("junk.png") != std::string::npos);
}

TEST_CASE("image: EXIF orientations map pixels like PIL's exif_transpose") {
  ImageU8 img;  // 3 wide, 2 high; pixel value = 10·y + x
  img.width = 3, img.height = 2;
  img.rgb.resize(18);
  for (int y = 0; y < 2; ++y)
    for (int x = 0; x < 3; ++x) img.rgb[(y * 3 + x) * 3] = uint8_t(10 * y + x);
  auto at = [](const ImageU8& m, int x, int y) { return int(m.pixel(x, y)[0]); };
  ImageU8 r6 = img;
  apply_exif_orientation(6, &r6);  // 90° clockwise: the bottom-left pixel goes to the top-left
  REQUIRE(r6.width == 2);
  REQUIRE(r6.height == 3);
  CHECK(at(r6, 0, 0) == 10);
  CHECK(at(r6, 1, 0) == 0);
  CHECK(at(r6, 0, 2) == 12);
  ImageU8 r8 = img;
  apply_exif_orientation(8, &r8);  // 90° counter-clockwise: the top-right pixel goes to the top-left
  CHECK(at(r8, 0, 0) == 2);
  CHECK(at(r8, 1, 2) == 10);
  ImageU8 r3 = img;
  apply_exif_orientation(3, &r3);
  CHECK(at(r3, 0, 0) == 12);
  ImageU8 r5 = img;
  apply_exif_orientation(5, &r5);  // transpose
  REQUIRE(r5.width == 2);
  CHECK(at(r5, 1, 2) == 12);  // out (x, y) <- in (y, x)
}

TEST_CASE("preprocess: input_decoded.png -> expected_518.png bit-exact (Pillow bicubic)") {
  if (!test::have_shared(std::string(kPre) + "/expected_518.png")) return;
  const auto dir = test::shared_dir() / kPre;
  ImageU8 src, want, got;
  REQUIRE(load_image((dir / "input_decoded.png").string(), &src).ok());
  REQUIRE(load_image((dir / "expected_518.png").string(), &want).ok());
  REQUIRE(preprocess_crop(src, PreprocessOptions{}, &got).ok());
  REQUIRE(got.width == want.width);
  REQUIRE(got.height == want.height);
  int max_diff = 0;
  int64_t differing = 0;
  for (size_t i = 0; i < got.rgb.size(); ++i) {
    const int d = std::abs(int(got.rgb[i]) - int(want.rgb[i]));
    max_diff = std::max(max_diff, d);
    differing += d != 0;
  }
  std::printf("preprocess: decoded PNG -> 518x%d: max |diff| %d, %lld of %zu values differ\n", got.height,
              max_diff, (long long)differing, got.rgb.size());
  CHECK(max_diff == 0);

  // The model input tensor: (u8/255 − mean)/std in fp32, planar.
  std::vector<float> chw(size_t(3) * got.width * got.height);
  to_model_input(got, chw.data());
  const size_t n = size_t(got.width) * got.height;
  CHECK(chw[0] == (float(got.rgb[0]) / 255.0f - 0.485f) / 0.229f);
  CHECK(chw[2 * n + 5] == (float(got.rgb[5 * 3 + 2]) / 255.0f - 0.406f) / 0.225f);
}

TEST_CASE("preprocess: input.jpg -> expected_518.png differs only by the JPEG decoder") {
  if (!test::have_shared(std::string(kPre) + "/input.jpg")) return;
  const auto dir = test::shared_dir() / kPre;
  ImageU8 jpg, pil, want, got;
  REQUIRE(load_image((dir / "input.jpg").string(), &jpg).ok());
  REQUIRE(load_image((dir / "input_decoded.png").string(), &pil).ok());
  REQUIRE(load_image((dir / "expected_518.png").string(), &want).ok());
  REQUIRE(jpg.width == pil.width);
  REQUIRE(jpg.height == pil.height);
  int dec_max = 0;
  double dec_sum = 0;
  for (size_t i = 0; i < jpg.rgb.size(); ++i) {
    const int d = std::abs(int(jpg.rgb[i]) - int(pil.rgb[i]));
    dec_max = std::max(dec_max, d);
    dec_sum += d;
  }
  REQUIRE(preprocess_crop(jpg, PreprocessOptions{}, &got).ok());
  REQUIRE(got.width == want.width);
  REQUIRE(got.height == want.height);
  int out_max = 0;
  double out_sum = 0;
  for (size_t i = 0; i < got.rgb.size(); ++i) {
    const int d = std::abs(int(got.rgb[i]) - int(want.rgb[i]));
    out_max = std::max(out_max, d);
    out_sum += d;
  }
  std::printf(
      "preprocess: stb vs PIL JPEG decode: max |diff| %d, mean %.3f; after resize to 518: max %d, mean "
      "%.3f\n",
      dec_max, dec_sum / double(jpg.rgb.size()), out_max, out_sum / double(got.rgb.size()));
  // Named tolerance: JPEG decoders (IDCT, chroma upsampling) differ by a few 8-bit units; more means a bug.
  constexpr int kJpegDecoderTolerance = 16;
  CHECK(dec_max <= kJpegDecoderTolerance);
  CHECK(out_max <= kJpegDecoderTolerance);
}

TEST_CASE("image: EXIF orientation tag read from a JPEG APP1 segment (both byte orders)") {
  // SOI, APP1 "Exif\0\0" + TIFF header + IFD0 with one entry (0x0112 SHORT = value), EOI.
  auto make = [](bool le, int value) {
    std::vector<uint8_t> t =
        le ? std::vector<uint8_t>{'I', 'I', 0x2A,           0, 8, 0, 0, 0, 1, 0, 0x12, 0x01, 3, 0, 1, 0,
                                  0,   0,   uint8_t(value), 0, 0, 0, 0, 0, 0, 0}
           : std::vector<uint8_t>{'M', 'M', 0, 0x2A,           0, 0, 0, 8, 0, 1, 0x01, 0x12, 0, 3, 0, 0,
                                  0,   1,   0, uint8_t(value), 0, 0, 0, 0, 0, 0};
    std::vector<uint8_t> j = {0xFF, 0xD8, 0xFF, 0xE1};
    const size_t len = 2 + 6 + t.size();
    j.push_back(uint8_t(len >> 8));
    j.push_back(uint8_t(len & 0xFF));
    for (char c : std::string("Exif\0\0", 6)) j.push_back(uint8_t(c));
    j.insert(j.end(), t.begin(), t.end());
    j.push_back(0xFF);
    j.push_back(0xD9);
    return j;
  };
  for (bool le : {true, false}) {
    CAPTURE(le);
    for (int v : {1, 3, 6, 8}) {
      const auto j = make(le, v);
      CHECK(jpeg_exif_orientation(j.data(), j.size()) == v);
    }
    auto bad = make(le, 9);  // out of range -> 1
    CHECK(jpeg_exif_orientation(bad.data(), bad.size()) == 1);
    auto cut = make(le, 6);
    cut.resize(20);  // truncated segment -> 1, no overread
    CHECK(jpeg_exif_orientation(cut.data(), cut.size()) == 1);
  }
  const uint8_t png_sig[8] = {0x89, 'P', 'N', 'G', 0x0D, 0x0A, 0x1A, 0x0A};
  CHECK(jpeg_exif_orientation(png_sig, sizeof png_sig) == 1);
}

TEST_CASE(
    "image: a rotated JPEG file (EXIF orientation 6 and 8) is read upright, its pixels where PIL puts them") {
  // Stored 32 wide × 16 high: the left half red, the right half blue (flat blocks, so the JPEG keeps them).
  const int w = 32, h = 16;
  std::vector<uint8_t> rgb(size_t(w) * h * 3);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      uint8_t* p = &rgb[(size_t(y) * w + x) * 3];
      p[0] = x < w / 2 ? 220 : 20;
      p[1] = 20;
      p[2] = x < w / 2 ? 20 : 220;
    }
  auto near = [](const uint8_t* p, int r, int b) {
    return std::abs(p[0] - r) < 40 && std::abs(p[2] - b) < 40;
  };
  // 6: rotate 90° clockwise to view (the stored left half comes on top); 8: counter-clockwise (at the
  // bottom).
  for (int o : {6, 8}) {
    CAPTURE(o);
    const auto path = test::tmp_dir("image_exif") / ("rotated" + std::to_string(o) + ".jpg");
    const std::string jpg = test::jpeg_with_orientation(w, h, rgb, o);
    {
      std::FILE* f = std::fopen(path.string().c_str(), "wb");
      REQUIRE(f);
      REQUIRE(std::fwrite(jpg.data(), 1, jpg.size(), f) == jpg.size());
      std::fclose(f);
    }
    ImageU8 img;
    REQUIRE(load_image(path.string(), &img).ok());
    CHECK(img.width == h);
    CHECK(img.height == w);
    const bool red_on_top = o == 6;
    CHECK(near(img.pixel(h / 2, 4), red_on_top ? 220 : 20, red_on_top ? 20 : 220));
    CHECK(near(img.pixel(h / 2, w - 5), red_on_top ? 20 : 220, red_on_top ? 220 : 20));
  }
}

TEST_CASE("image: RGBA PNG is composited over white like Pillow's alpha_composite; grey+alpha drops alpha") {
  // 4 pixels: (colour, alpha) = (0, 0), (0, 128), (200, 255), (100, 64).
  const uint8_t rgba[16] = {0, 0, 0, 0, 0, 0, 0, 128, 200, 10, 20, 255, 100, 100, 100, 64};
  std::vector<uint8_t> png;
  auto sink = [](void* ctx, void* data, int size) {
    auto* v = static_cast<std::vector<uint8_t>*>(ctx);
    v->insert(v->end(), static_cast<uint8_t*>(data), static_cast<uint8_t*>(data) + size);
  };
  REQUIRE(stbi_write_png_to_func(sink, &png, 4, 1, 4, rgba, 16) != 0);
  ImageU8 img;
  REQUIRE(decode_image(png.data(), png.size(), "rgba.png", &img).ok());
  REQUIRE(img.width == 4);
  // Fully transparent -> white; opaque -> unchanged.
  CHECK(img.pixel(0, 0)[0] == 255);
  CHECK(img.pixel(2, 0)[0] == 200);
  CHECK(img.pixel(2, 0)[1] == 10);
  // Partial alpha: c·a/255 + 255·(1 − a/255), rounded (Pillow's 7-bit fixed point: 127 for (0, 128)).
  CHECK(img.pixel(1, 0)[0] == 127);
  CHECK(std::abs(int(img.pixel(3, 0)[2]) - int(std::lround(100.0 * 64 / 255 + 255.0 * 191 / 255))) <= 1);
  const uint8_t la[4] = {50, 0, 90, 128};
  png.clear();
  REQUIRE(stbi_write_png_to_func(sink, &png, 2, 1, 2, la, 4) != 0);
  REQUIRE(decode_image(png.data(), png.size(), "la.png", &img).ok());
  CHECK(img.pixel(0, 0)[0] == 50);  // PIL LA -> RGB ignores alpha
  CHECK(img.pixel(1, 0)[2] == 90);
}
