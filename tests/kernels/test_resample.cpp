// Resample kernels: bilinear (align_corners) on every ISA against the reference, antialiased bicubic against
// the double-precision formula and the golden DINO pos-embed, Pillow BICUBIC against the golden preprocessing
// image. stb_image's implementation comes from Debian's libstb.a (linked by CMake target sure_stb); never
// define it here.
#include <doctest/doctest.h>
#include <stb_image.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <random>
#include <string>
#include <vector>

#include "kernels/cpu.h"
#include "kernels/resample/resample.h"
#include "tests/kernels/isa_scope.h"
#include "tests/random_data.h"
#include "tests/test_support.h"

namespace sk = sure::kernels;

namespace {

using sure::test::available_isas;
using sure::test::IsaScope;

// Named tolerances.
constexpr float kBilinearTol = 0.0f;  // every variant is bit-identical to the reference (no FMA, same order)
constexpr float kAffineTol = 1e-4f;   // bilinear reproduces an affine ramp up to fp32 rounding
// fp32 weights and sums vs double (max |x| = 1): ~13 taps × 2 passes of fp32 rounding (observed 2.6e-6).
constexpr double kBicubicF32VsF64Rel = 5e-6;
constexpr double kPosEmbedTol = 2e-6;  // golden dino_pos_embed, max-abs (golden README §7), double weights
constexpr double kPosEmbedF32Tol = 2.4e-7;  // torch-order fp32 path: 2 ulp at the largest |x| (1.3)
// stb_image's JPEG decoder (IDCT, chroma upsampling) vs PIL's libjpeg, seen through the resize: observed max
// 3, mean 0.094 on the golden frame. A resize bug would show as larger, structured differences.
constexpr int kJpegDecoderTol = 4;
constexpr double kJpegDecoderMeanTol = 0.25;
constexpr int kPillowVsFloatTol = 2;  // uint8 Pillow vs rounded double resize (intermediate rounding)

float max_abs_diff(const std::vector<float>& a, const std::vector<float>& b) {
  float m = 0.0f;
  for (size_t i = 0; i < a.size(); ++i) m = std::max(m, std::abs(a[i] - b[i]));
  return m;
}

// Minimal safetensors reader for the test: 8-byte little-endian header length, JSON header, raw data. Returns
// the named F32 tensor (and its shape), or false with a message.
bool read_safetensor_f32(const std::string& path, const std::string& name, std::vector<float>* data,
                         std::vector<int64_t>* shape, std::string* err) {
  std::ifstream f(path, std::ios::binary);
  if (!f) return *err = "cannot open " + path, false;
  uint64_t n = 0;
  unsigned char len[8];
  if (!f.read(reinterpret_cast<char*>(len), 8)) return *err = "truncated " + path, false;
  for (int i = 7; i >= 0; --i) n = (n << 8) | len[i];
  std::string header(n, '\0');
  if (!f.read(header.data(), static_cast<std::streamsize>(n)))
    return *err = "truncated header in " + path, false;
  const size_t key = header.find("\"" + name + "\"");
  if (key == std::string::npos) return *err = "tensor " + name + " not in " + path, false;
  const size_t obj_end = header.find('}', key);
  const std::string obj = header.substr(key, obj_end - key);
  if (obj.find("\"F32\"") == std::string::npos) return *err = name + " is not F32", false;
  const auto numbers_after = [&](const std::string& field) {
    std::vector<int64_t> v;
    size_t p = obj.find("\"" + field + "\"");
    if (p == std::string::npos) return v;
    p = obj.find('[', p);
    const size_t e = obj.find(']', p);
    std::string inner = obj.substr(p + 1, e - p - 1);
    for (char& ch : inner)
      if (ch == ',') ch = ' ';
    size_t pos = 0;
    while (pos < inner.size()) {
      while (pos < inner.size() && inner[pos] == ' ') ++pos;
      if (pos >= inner.size()) break;
      size_t used = 0;
      v.push_back(std::stoll(inner.substr(pos), &used));
      pos += used;
    }
    return v;
  };
  *shape = numbers_after("shape");
  const std::vector<int64_t> off = numbers_after("data_offsets");
  if (off.size() != 2) return *err = "bad data_offsets for " + name, false;
  int64_t count = 1;
  for (int64_t s : *shape) count *= s;
  if ((off[1] - off[0]) != count * 4) return *err = "size mismatch for " + name, false;
  data->resize(count);
  f.seekg(static_cast<std::streamoff>(8 + n + off[0]));
  if (!f.read(reinterpret_cast<char*>(data->data()), count * 4))
    return *err = "truncated data for " + name, false;
  return true;
}

struct Image8 {
  int w = 0, h = 0, c = 0;
  std::vector<uint8_t> px;
};

bool load_image(const std::string& path, int channels, Image8* img) {
  int w = 0, h = 0, n = 0;
  unsigned char* p = stbi_load(path.c_str(), &w, &h, &n, channels);
  if (!p) return false;
  img->w = w;
  img->h = h;
  img->c = channels;
  img->px.assign(p, p + static_cast<size_t>(w) * h * channels);
  stbi_image_free(p);
  return true;
}

// The official crop-mode height: round(h·(518/w)/14)·14 with Python's round (half to even).
int crop_mode_height(int w, int h, int target = 518) {
  const double v = h * (static_cast<double>(target) / w) / 14.0;
  double r = std::floor(v);
  const double frac = v - r;
  if (frac > 0.5 || (frac == 0.5 && std::fmod(r, 2.0) != 0.0)) r += 1.0;
  return static_cast<int>(r) * 14;
}

}  // namespace

TEST_CASE("bilinear align_corners: every ISA bit-identical to the reference, any thread count") {
  IsaScope scope;
  struct Shape {
    int h, w, c, oh, ow;
  };
  const Shape shapes[] = {{1, 1, 1, 5, 7},      {5, 7, 3, 1, 1},     {5, 7, 17, 11, 13}, {14, 19, 32, 27, 37},
                          {27, 37, 33, 54, 74}, {6, 6, 16, 6, 9},    {9, 5, 1, 9, 5},    {3, 4, 31, 7, 4},
                          {8, 3, 15, 3, 8},     {13, 11, 64, 29, 23}};
  for (sk::Isa isa : available_isas()) {
    REQUIRE(sk::set_isa(isa));
    for (const Shape& s : shapes) {
      const std::string isa_s = sk::isa_name(isa);
      CAPTURE(isa_s);
      CAPTURE(s.h);
      CAPTURE(s.w);
      CAPTURE(s.c);
      CAPTURE(s.oh);
      CAPTURE(s.ow);
      const auto x = sure::test::uniform_floats(static_cast<size_t>(s.h) * s.w * s.c, 7u + s.c);
      std::vector<float> ref(static_cast<size_t>(s.oh) * s.ow * s.c), y1(ref.size(), -9.0f),
          y2(ref.size(), 9.0f);
      sk::resize_bilinear_align_corners_reference(x.data(), s.h, s.w, s.c, ref.data(), s.oh, s.ow);
      sk::resize_bilinear_align_corners(x.data(), s.h, s.w, s.c, y1.data(), s.oh, s.ow, 1);
      sk::resize_bilinear_align_corners(x.data(), s.h, s.w, s.c, y2.data(), s.oh, s.ow, 2);
      CHECK(max_abs_diff(ref, y1) <= kBilinearTol);
      CHECK(std::memcmp(y1.data(), y2.data(), y1.size() * sizeof(float)) == 0);
      // A band of output rows is the same rows of the whole resize, bit for bit.
      const int r0 = s.oh / 3, r1 = s.oh - s.oh / 4;
      const size_t row = static_cast<size_t>(s.ow) * s.c;
      std::vector<float> band((r1 - r0) * row, -7.0f);
      sk::resize_bilinear_align_corners_rows(x.data(), s.h, s.w, s.c, band.data(), s.oh, s.ow, r0, r1, 2);
      CHECK(std::memcmp(band.data(), y1.data() + r0 * row, band.size() * sizeof(float)) == 0);
    }
  }
}

TEST_CASE("bilinear align_corners: reproduces an affine ramp and the corners, copies at equal size") {
  const int h = 7, w = 5, c = 3, oh = 16, ow = 9;
  std::vector<float> x(h * w * c);
  for (int i = 0; i < h; ++i)
    for (int j = 0; j < w; ++j)
      for (int ch = 0; ch < c; ++ch) x[(i * w + j) * c + ch] = 2.0f * i - 3.0f * j + 0.5f * ch;
  std::vector<float> y(oh * ow * c);
  sk::resize_bilinear_align_corners(x.data(), h, w, c, y.data(), oh, ow, 1);
  for (int i = 0; i < oh; ++i)
    for (int j = 0; j < ow; ++j)
      for (int ch = 0; ch < c; ++ch) {
        const double si = i * (h - 1.0) / (oh - 1.0), sj = j * (w - 1.0) / (ow - 1.0);
        CHECK(std::abs(y[(i * ow + j) * c + ch] - (2.0 * si - 3.0 * sj + 0.5 * ch)) <= kAffineTol);
      }
  // align_corners=True maps corners onto corners exactly.
  for (int ch = 0; ch < c; ++ch) {
    CHECK(y[ch] == x[ch]);
    CHECK(y[((oh - 1) * ow + ow - 1) * c + ch] == x[((h - 1) * w + w - 1) * c + ch]);
  }
  std::vector<float> same(x.size());
  sk::resize_bilinear_align_corners(x.data(), h, w, c, same.data(), h, w, 2);
  CHECK(same == x);
}

TEST_CASE("bicubic antialias: fp32 torch weights vs the double formula, identity and constants") {
  struct Shape {
    int h, w, c, oh, ow;
  };
  const Shape shapes[] = {{37, 37, 5, 12, 16}, {37, 37, 3, 21, 37}, {37, 37, 1, 27, 37}, {5, 7, 17, 11, 13},
                          {12, 16, 2, 37, 37}, {1, 1, 3, 3, 2},     {9, 4, 33, 1, 1},    {37, 37, 4, 37, 16}};
  for (const Shape& s : shapes) {
    CAPTURE(s.h);
    CAPTURE(s.w);
    CAPTURE(s.c);
    CAPTURE(s.oh);
    CAPTURE(s.ow);
    const auto x = sure::test::uniform_floats(static_cast<size_t>(s.h) * s.w * s.c, 11u + s.oh);
    std::vector<float> a(static_cast<size_t>(s.oh) * s.ow * s.c), b(a.size());
    sk::resize_bicubic_aa(x.data(), s.h, s.w, s.c, a.data(), s.oh, s.ow);
    sk::resize_bicubic_aa_reference(x.data(), s.h, s.w, s.c, b.data(), s.oh, s.ow);
    CHECK(max_abs_diff(a, b) <= kBicubicF32VsF64Rel * 1.0);  // |x| <= 1
    // A constant map stays constant (weights are normalised).
    std::vector<float> k(x.size(), 0.75f), ky(a.size());
    sk::resize_bicubic_aa(k.data(), s.h, s.w, s.c, ky.data(), s.oh, s.ow);
    for (float v : ky) CHECK(std::abs(v - 0.75f) <= 1e-6f);
  }
  const auto x = sure::test::uniform_floats(37 * 37 * 4, 3);
  std::vector<float> y(x.size());
  sk::resize_bicubic_aa(x.data(), 37, 37, 4, y.data(), 37, 37);
  CHECK(y == x);  // 37 -> 37 is the identity
}

TEST_CASE("bicubic antialias: golden DINO pos-embed 37x37 -> 12x16") {
  const std::string rel = "golden/lingbot-tiny-a/expected.safetensors";
  if (!sure::test::have_shared(rel) || !sure::test::have_shared("golden/lingbot-tiny-a/weights.safetensors"))
    return;
  const auto dir = sure::test::shared_dir() / "golden/lingbot-tiny-a";
  std::vector<float> pos, expected;
  std::vector<int64_t> pos_shape, exp_shape;
  std::string err;
  REQUIRE_MESSAGE(read_safetensor_f32((dir / "weights.safetensors").string(),
                                      "aggregator.patch_embed.pos_embed", &pos, &pos_shape, &err),
                  err);
  REQUIRE_MESSAGE(read_safetensor_f32((dir / "expected.safetensors").string(), "dino_pos_embed", &expected,
                                      &exp_shape, &err),
                  err);
  REQUIRE(pos_shape == std::vector<int64_t>{1, 1370, 128});
  REQUIRE(exp_shape == std::vector<int64_t>{193, 128});
  const int dim = 128, gh = 12, gw = 16;
  std::vector<float> out(static_cast<size_t>(1 + gh * gw) * dim), out64(out.size());
  std::copy(pos.begin(), pos.begin() + dim, out.begin());  // cls row is kept
  std::copy(pos.begin(), pos.begin() + dim, out64.begin());
  // The patch part [37·37, dim] is already HWC.
  sk::resize_bicubic_aa(pos.data() + dim, 37, 37, dim, out.data() + dim, gh, gw);
  sk::resize_bicubic_aa_reference(pos.data() + dim, 37, 37, dim, out64.data() + dim, gh, gw);
  double max_abs = 0, max_abs64 = 0, max_ref = 0;
  for (size_t i = 0; i < out.size(); ++i) {
    max_abs = std::max(max_abs, static_cast<double>(std::abs(out[i] - expected[i])));
    max_abs64 = std::max(max_abs64, static_cast<double>(std::abs(out64[i] - expected[i])));
    max_ref = std::max(max_ref, static_cast<double>(std::abs(expected[i])));
  }
  std::printf(
      "dino_pos_embed 37x37->12x16: max|d| fp32-torch-order %.3g, double-weights %.3g (max|x| %.3g)\n",
      max_abs, max_abs64, max_ref);
  CHECK(max_abs <= kPosEmbedF32Tol);
  CHECK(max_abs64 <= kPosEmbedTol);
}

TEST_CASE("pillow bicubic u8: agrees with the double-precision resize within intermediate rounding") {
  struct Shape {
    int w, h, c, ow, oh;
  };
  const Shape shapes[] = {{64, 48, 3, 37, 29}, {17, 23, 1, 40, 9}, {5, 7, 4, 5, 3},  {33, 5, 2, 33, 11},
                          {9, 9, 3, 9, 9},     {1, 1, 3, 4, 2},    {17, 6, 1, 40, 6}};
  for (const Shape& s : shapes) {
    CAPTURE(s.w);
    CAPTURE(s.h);
    CAPTURE(s.c);
    CAPTURE(s.ow);
    CAPTURE(s.oh);
    std::mt19937 rng(s.w * 31 + s.h);
    std::vector<uint8_t> img(static_cast<size_t>(s.w) * s.h * s.c);
    // A smooth image plus mild noise keeps the cubic's overshoot (and so the clamping) small.
    for (int y = 0; y < s.h; ++y)
      for (int x = 0; x < s.w; ++x)
        for (int ch = 0; ch < s.c; ++ch)
          img[(y * s.w + x) * s.c + ch] = static_cast<uint8_t>(std::clamp(
              128.0 + 80.0 * std::sin(0.3 * x + 0.2 * y + ch) + static_cast<double>(rng() % 9) - 4.0, 0.0,
              255.0));
    std::vector<uint8_t> out(static_cast<size_t>(s.ow) * s.oh * s.c);
    sk::resize_bicubic_pillow_u8(img.data(), s.w, s.h, s.c, out.data(), s.ow, s.oh);
    std::vector<float> xf(img.begin(), img.end()), yf(out.size());
    sk::resize_bicubic_aa_reference(xf.data(), s.h, s.w, s.c, yf.data(), s.oh, s.ow);
    int worst = 0;
    for (size_t i = 0; i < out.size(); ++i) {
      const int r = static_cast<int>(std::lround(std::clamp(yf[i], 0.0f, 255.0f)));
      worst = std::max(worst, std::abs(r - out[i]));
    }
    CHECK(worst <= kPillowVsFloatTol);
  }
  // Equal size is a copy.
  std::vector<uint8_t> img(6 * 4 * 3), out(img.size());
  for (size_t i = 0; i < img.size(); ++i) img[i] = static_cast<uint8_t>(i * 7);
  sk::resize_bicubic_pillow_u8(img.data(), 6, 4, 3, out.data(), 6, 4);
  CHECK(out == img);
}

TEST_CASE("pillow bicubic u8: golden preprocessing input_decoded.png -> expected_518.png bit-exact") {
  const std::string base = "golden/lingbot-tiny-a/preproc/";
  if (!sure::test::have_shared(base + "input_decoded.png") ||
      !sure::test::have_shared(base + "expected_518.png"))
    return;
  const auto dir = sure::test::shared_dir() / base;
  Image8 in, expected;
  REQUIRE(load_image((dir / "input_decoded.png").string(), 3, &in));
  REQUIRE(load_image((dir / "expected_518.png").string(), 3, &expected));
  const int ow = 518, oh = crop_mode_height(in.w, in.h);
  REQUIRE(in.w == 640);
  REQUIRE(in.h == 480);
  REQUIRE(oh == 392);  // no centre crop needed (392 <= 518)
  REQUIRE(expected.w == ow);
  REQUIRE(expected.h == oh);
  std::vector<uint8_t> out(static_cast<size_t>(ow) * oh * 3);
  sk::resize_bicubic_pillow_u8(in.px.data(), in.w, in.h, 3, out.data(), ow, oh);
  int64_t differ = 0;
  int worst = 0;
  for (size_t i = 0; i < out.size(); ++i) {
    const int d = std::abs(static_cast<int>(out[i]) - expected.px[i]);
    differ += d != 0;
    worst = std::max(worst, d);
  }
  std::printf(
      "pillow bicubic 640x480 -> 518x392 from input_decoded.png: %lld of %zu values differ, max |d| %d\n",
      static_cast<long long>(differ), out.size(), worst);
  CHECK(differ == 0);

  // Same pipeline from the JPEG through stb_image's decoder (differs from libjpeg's IDCT / chroma
  // upsampling).
  if (!sure::test::have_shared(base + "input.jpg")) return;
  Image8 jpg;
  REQUIRE(load_image((dir / "input.jpg").string(), 3, &jpg));
  REQUIRE(jpg.w == in.w);
  REQUIRE(jpg.h == in.h);
  int64_t dec_differ = 0;
  int dec_worst = 0;
  for (size_t i = 0; i < jpg.px.size(); ++i) {
    const int d = std::abs(static_cast<int>(jpg.px[i]) - in.px[i]);
    dec_differ += d != 0;
    dec_worst = std::max(dec_worst, d);
  }
  sk::resize_bicubic_pillow_u8(jpg.px.data(), jpg.w, jpg.h, 3, out.data(), ow, oh);
  int64_t res_differ = 0;
  int res_worst = 0;
  double sum = 0;
  for (size_t i = 0; i < out.size(); ++i) {
    const int d = std::abs(static_cast<int>(out[i]) - expected.px[i]);
    res_differ += d != 0;
    res_worst = std::max(res_worst, d);
    sum += d;
  }
  std::printf("stb_image JPEG decode vs PIL decode: %lld of %zu values differ, max |d| %d\n",
              static_cast<long long>(dec_differ), jpg.px.size(), dec_worst);
  std::printf(
      "resized from stb-decoded JPEG vs expected_518.png: %lld values differ, max |d| %d, mean |d| %.4f\n",
      static_cast<long long>(res_differ), res_worst, sum / static_cast<double>(out.size()));
  CHECK(res_worst <= kJpegDecoderTol);
  CHECK(sum / static_cast<double>(out.size()) < kJpegDecoderMeanTol);
}
