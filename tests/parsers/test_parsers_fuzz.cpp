// Bounded mutation fuzzing of every reader besides the checkpoints (those are in tests/weights/test_fuzz.cpp;
// the y4m reader has its own): JSON, the PNG/JPEG front ends (runtime decode_image, surecore's ReadPng16
// and ReadImageInfo), PFM, PLY (binary and ASCII), TUM / KITTI trajectories and g2o graphs.
// Each seed is a valid file built here; each mutated input must parse or fail with one non-empty line. Under
// SURE_SANITIZE=ON (ASan + UBSan, .ci/run) a memory or UB error is the failure this looks for.
// SURE_FUZZ_ITERS sets the iterations per target (default 300).
#include <doctest/doctest.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <sstream>

#include "runtime/format/json.h"
#include "runtime/image/image.h"
#include "surecore/io/g2o_io.h"
#include "surecore/io/image_io.h"
#include "surecore/io/ply_io.h"
#include "surecore/io/trajectory_io.h"
#include "tests/fuzz_support.h"
#include "tests/test_support.h"

namespace fs = std::filesystem;

namespace {

using Rng = sure::test::FuzzRng;

// 1-3 edits, biased to the first `head` bytes (the header) three times in four.
std::string mutate(std::string b, Rng& r, size_t head) {
  static const char* const tokens[] = {"-1",
                                       "0",
                                       "nan",
                                       "inf",
                                       "99999999999",
                                       "1e308",
                                       " ",
                                       "\n",
                                       "{",
                                       "\"",
                                       "end_header\n",
                                       "element vertex 4294967295\n",
                                       "VERTEX_SE3:QUAT"};
  for (int k = 0, n = 1 + static_cast<int>(r.below(3)); k < n && !b.empty(); ++k) {
    const size_t lim = r.below(4) && head > 0 ? std::min(head, b.size()) : b.size();
    const size_t p = r.below(lim);
    switch (r.below(6)) {
      case 0:
        b[p] ^= static_cast<char>(1 << r.below(8));
        break;
      case 1:
        b[p] = static_cast<char>(r.next());
        break;
      case 2:
        b.resize(p);
        break;
      case 3:
        b.insert(p, tokens[r.below(sizeof tokens / sizeof *tokens)]);
        break;
      case 4:
        b.erase(p, 1 + r.below(8));
        break;
      default: {  // a big-endian and little-endian integer overwrite (PNG and PLY sizes)
        const uint32_t v = r.below(2) ? static_cast<uint32_t>(r.next()) : 0x7FFFFFFFu;
        for (size_t i = 0; i < 4 && p + i < b.size(); ++i) b[p + i] = static_cast<char>(v >> (8 * (3 - i)));
      }
    }
  }
  return b;
}

void write_file(const fs::path& p, const std::string& b) {
  std::ofstream(p, std::ios::binary).write(b.data(), static_cast<std::streamsize>(b.size()));
}

// Runs `parse` on `sure::test::fuzz_iterations()` mutations of `seed`; every failure must be one non-empty
// line.
template <class Parse>
void fuzz(const char* label, const std::string& seed, size_t head, uint64_t rng_seed, Parse parse) {
  Rng r{rng_seed};
  int ok = 0, refused = 0;
  REQUIRE(parse(seed).empty());  // the seed itself is valid
  for (int i = 0; i < sure::test::fuzz_iterations(); ++i) {
    const std::string err = parse(mutate(seed, r, head));
    if (err.empty()) {
      ++ok;
      continue;
    }
    ++refused;
    CHECK(err.find('\n') == std::string::npos);
  }
  MESSAGE(label << ": " << ok << " parsed, " << refused << " refused");
  CHECK(refused > 0);
}

template <class St>
std::string msg(const St& s) {
  return s.ok() ? std::string() : s.message().empty() ? std::string("(empty message)") : s.message();
}

fs::path scratch(const char* name) {
  return sure::test::tmp_dir("parsers_fuzz") / name;
}

}  // namespace

TEST_CASE("fuzz: JSON") {
  const std::string seed =
      "{\"width\": 32, \"height\": 24, \"fx\": 30.5, \"fy\": 30, \"cx\": 16, \"cy\": 12, \"depth_scale\": "
      "1000,"
      " \"list\": [1, -2.5e3, true, false, null, \"\\u00e9\\n\"], \"nested\": {\"a\": {\"b\": []}}}";
  fuzz("json", seed, seed.size(), 21, [](const std::string& b) {
    sure::JsonValue v;
    return msg(sure::json_parse(b, &v));
  });
}

TEST_CASE("fuzz: PNG and JPEG front ends (runtime decode, 16-bit depth, RGB, header info)") {
  const int w = 20, h = 12;
  std::vector<uint16_t> d(w * h);
  for (int i = 0; i < w * h; ++i) d[i] = static_cast<uint16_t>(500 + 37 * i);
  const std::string png16 = sure::core::EncodePng16(d.data(), w, h);
  const fs::path p = scratch("m.png");
  fuzz("png16", png16, 64, 22, [&](const std::string& b) {
    write_file(p, b);
    sure::core::Image16 im;
    sure::core::ImageInfo info;
    (void)sure::core::ReadImageInfo(p.string(), &info);
    sure::ImageU8 u8;
    (void)sure::decode_image(reinterpret_cast<const uint8_t*>(b.data()), b.size(), "m.png", &u8);
    return msg(sure::core::ReadPng16(p.string(), &im));
  });
  const fs::path jpg = sure::test::shared_dir() / "golden/lingbot-tiny-a/frames/000.png";
  if (!sure::test::have_shared("golden/lingbot-tiny-a/frames/000.png")) return;
  std::ifstream f(jpg, std::ios::binary);
  std::stringstream ss;
  ss << f.rdbuf();
  fuzz("png8 (golden frame)", ss.str(), 256, 23, [](const std::string& b) {
    sure::ImageU8 u8;
    return msg(sure::decode_image(reinterpret_cast<const uint8_t*>(b.data()), b.size(), "frame.png", &u8));
  });
}

TEST_CASE("fuzz: PFM") {
  std::string pfm = "Pf\n6 4\n-1.0\n";
  for (int i = 0; i < 24; ++i) {
    const float v = 1.0f + 0.25f * i;
    pfm.append(reinterpret_cast<const char*>(&v), 4);
  }
  const fs::path p = scratch("m.pfm");
  fuzz("pfm", pfm, 14, 24, [&](const std::string& b) {
    write_file(p, b);
    sure::core::ImageF im;
    return msg(sure::core::ReadPfm(p.string(), &im));
  });
}

TEST_CASE("fuzz: PLY (binary and ASCII)") {
  sure::core::PointCloud pc;
  for (int i = 0; i < 16; ++i) {
    pc.points.emplace_back(0.1 * i, -0.2 * i, 1.0 + i);
    pc.colors.push_back({uint8_t(i), uint8_t(2 * i), uint8_t(3 * i)});
  }
  const fs::path p = scratch("m.ply");
  for (bool binary : {true, false}) {
    REQUIRE(sure::core::WritePly(p.string(), pc, binary).ok());
    std::ifstream f(p, std::ios::binary);
    std::stringstream ss;
    ss << f.rdbuf();
    const std::string seed = ss.str();
    fuzz(binary ? "ply binary" : "ply ascii", seed, seed.find("end_header") + 11, binary ? 25 : 26,
         [&](const std::string& b) {
           write_file(p, b);
           sure::core::PointCloud out;
           return msg(sure::core::ReadPly(p.string(), &out));
         });
  }
}

TEST_CASE("fuzz: TUM and KITTI trajectories, g2o graphs") {
  std::string tum = "# timestamp tx ty tz qx qy qz qw\n", kitti, g2o;
  for (int i = 0; i < 6; ++i) {
    tum += std::to_string(1305031102.1 + 0.03 * i) + " " + std::to_string(0.1 * i) +
           " 0.5 -0.2 0 0 0.0998 0.995\n";
    kitti += "1 0 0 " + std::to_string(0.1 * i) + " 0 1 0 0 0 0 1 " + std::to_string(0.2 * i) + "\n";
    g2o += "VERTEX_SE3:QUAT " + std::to_string(i) + " " + std::to_string(i) + " 0 0 0 0 0 1\n";
    if (i > 0)
      g2o += "EDGE_SE3:QUAT " + std::to_string(i - 1) + " " + std::to_string(i) +
             " 1 0 0 0 0 0 1 1 0 0 0 0 0 1 0 0 0 0 1 0 0 0 1 0 0 1 0 1\n";
  }
  const fs::path p = scratch("m.txt");
  fuzz("tum", tum, tum.size(), 27, [&](const std::string& b) {
    write_file(p, b);
    sure::core::Trajectory t;
    return msg(sure::core::ReadTumTrajectory(p.string(), &t));
  });
  fuzz("kitti", kitti, kitti.size(), 28, [&](const std::string& b) {
    write_file(p, b);
    sure::core::Trajectory t;
    return msg(sure::core::ReadKittiTrajectory(p.string(), &t));
  });
  fuzz("g2o", g2o, g2o.size(), 29, [](const std::string& b) {
    sure::core::G2oFile f;
    return msg(sure::core::ParseG2o(b, "m.g2o", &f));
  });
}
