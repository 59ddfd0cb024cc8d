// Round 3 of the hostile-input report at the parser level: the ATE stamp association against its quadratic
// definition (evo's argmin, first index on ties) on stamps with duplicates, offsets and non-finite values; the
// readers refusing FIFOs and over-long files without blocking; the y4m header's repeated fields and CRLF end;
// the CRC-32 paths against the bytewise definition at every length and alignment.
#include <doctest/doctest.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <random>
#include <vector>

#include "runtime/format/crc32.h"
#include "runtime/format/mapped_file.h"
#include "runtime/image/image.h"
#include "runtime/image/y4m.h"
#include "surecore/eval/eval_ate.h"
#include "surecore/io/atomic_file.h"
#include "surecore/io/g2o_io.h"
#include "surecore/io/image_io.h"
#include "surecore/io/ply_io.h"
#include "surecore/io/trajectory_io.h"
#include "tests/test_support.h"
#include "weights_tools/checkpoint.h"
#include "weights_tools/pickle_reader.h"

namespace fs = std::filesystem;

namespace {

// The definition: for each stamp of the shorter side, the argmin over the longer side, first index on ties.
sure::core::Association Reference(const std::vector<double>& ref, const std::vector<double>& est,
                                  double max_diff, double offset) {
  const bool est_longer = est.size() > ref.size();
  const std::vector<double>& s = est_longer ? ref : est;
  const std::vector<double>& l = est_longer ? est : ref;
  const double o = est_longer ? offset : -offset;
  sure::core::Association a;
  for (size_t i = 0; i < s.size(); ++i) {
    size_t best = 0;
    double d = std::numeric_limits<double>::infinity();
    for (size_t j = 0; j < l.size(); ++j)
      if (const double e = std::abs((l[j] + o) - s[i]); e < d) d = e, best = j;
    if (!l.empty() && d <= max_diff) {
      a.ref_index.push_back(int(est_longer ? i : best));
      a.est_index.push_back(int(est_longer ? best : i));
    }
  }
  return a;
}

// Parses `pickle` in a child process; returns the child's peak RSS in MiB, and whether the parse was refused
// with a message containing `want`.
long PickleChildPeakMiB(const std::string& pickle, const char* want, bool* refused) {
  const pid_t pid = fork();
  if (pid == 0) {
    sure::wt::Pickle p;
    const sure::Status s =
        sure::wt::parse_pickle(reinterpret_cast<const uint8_t*>(pickle.data()), pickle.size(), &p);
    _exit(!s.ok() && s.message().find(want) != std::string::npos ? 0 : 1);
  }
  int status = 0;
  rusage ru{};
  REQUIRE(wait4(pid, &status, 0, &ru) == pid);
  *refused = WIFEXITED(status) && WEXITSTATUS(status) == 0;
  return ru.ru_maxrss / 1024;
}

}  // namespace

TEST_CASE("round 3: a flood of small pickle objects is refused within the parser's memory cap") {
  const std::string proto = "\x80\x02";
  std::string tuples = proto;
  for (int i = 0; i < (1 << 21); ++i) tuples += std::string(")\x94") + '0';
  const std::vector<std::string> floods = {
      proto + std::string(1u << 21, ']'),  // 2^21 empty lists on the stack
      tuples,                              // EMPTY_TUPLE MEMOIZE POP, 2^21 times
      proto + std::string(8u << 20, '('),  // MARKs only: no object at all
  };
  for (const std::string& flood : floods) {
    bool refused = false;
    const long peak = PickleChildPeakMiB(flood, "MiB of objects: not a state dict", &refused);
    CAPTURE(flood.size());
    CHECK(refused);
#if defined(__SANITIZE_ADDRESS__)
    MESSAGE("peak " << peak
                    << " MiB under ASan (shadow memory and quarantine): the 200 MiB bound is the "
                       "release build's");
#else
    CHECK(peak <= 200);
#endif
  }
}

TEST_CASE("round 3: the stamp association equals its quadratic definition") {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(0, 10);
  for (int trial = 0; trial < 200; ++trial) {
    const int n = 1 + trial % 37, m = 1 + (trial * 7) % 41;
    std::vector<double> ref(n), est(m);
    for (double& t : ref) t = std::round(u(rng) * 20) / 20;  // on a grid: duplicates and equal distances
    for (double& t : est) t = std::round(u(rng) * 40) / 40;
    if (trial % 5 == 0) ref[0] = std::nan("");
    if (trial % 7 == 0) est[m - 1] = std::numeric_limits<double>::infinity();
    const double max_diff = trial % 3 == 0 ? 0.01 : 0.05, offset = trial % 4 == 0 ? 0.025 : 0.0;
    const sure::core::Association got = sure::core::AssociateTimestamps(ref, est, max_diff, offset);
    const sure::core::Association want = Reference(ref, est, max_diff, offset);
    CAPTURE(trial);
    CHECK(got.ref_index == want.ref_index);
    CHECK(got.est_index == want.est_index);
  }
}

TEST_CASE("round 3: readers refuse FIFOs at once and files above their limit unread") {
  const fs::path dir = sure::test::tmp_dir("parsers_round3");
  fs::remove_all(dir);
  fs::create_directories(dir);
  const fs::path fifo = dir / "f";
  REQUIRE(mkfifo(fifo.c_str(), 0644) == 0);
  std::string bytes;
  const sure::core::Status a = sure::core::ReadFileToString(fifo.string(), &bytes);
  CHECK(a.message().find("not a regular file") != std::string::npos);
  const sure::Status b = sure::read_small_file(fifo.string(), 1 << 20, &bytes);
  CHECK(b.message().find("not a regular file") != std::string::npos);
  sure::MappedFile m;
  CHECK(sure::MappedFile::open(fifo.string(), &m).message().find("not a regular file") != std::string::npos);
  sure::core::G2oFile g;
  CHECK(sure::core::ReadG2o("/dev/zero", &g).message().find("not a regular file") != std::string::npos);
  const fs::path big = dir / "big.txt";
  std::ofstream(big) << "x";
  fs::resize_file(big, 1001);
  CHECK(sure::core::ReadFileToString(big.string(), &bytes, 1000).message().find("more than") !=
        std::string::npos);
  CHECK(sure::read_small_file(big.string(), 1000, &bytes).message().find("more than") != std::string::npos);
  REQUIRE(sure::core::ReadFileToString(big.string(), &bytes, 1001).ok());
  CHECK(bytes.size() == 1001);
}

TEST_CASE("round 3: a y4m header gives each field once and ends in LF") {
  sure::Y4mHeader h;
  CHECK(sure::parse_y4m_header("YUV4MPEG2 W64 W32 H48", &h).message().find("W twice") != std::string::npos);
  CHECK(sure::parse_y4m_header("YUV4MPEG2 W64 H48 C420jpeg C444", &h).message().find("C twice") !=
        std::string::npos);
  CHECK(sure::parse_y4m_header("YUV4MPEG2 W64 H48 C420jpeg\r", &h).message().find("CRLF") !=
        std::string::npos);
  CHECK(sure::parse_y4m_header("YUV4MPEG2 W64 H48 XYSCSS=420JPEG XCOLORRANGE=FULL", &h).ok());
}

TEST_CASE("round 3: CRC-32 of every length and alignment equals the bytewise definition, in every variant") {
  std::mt19937 rng(3);
  std::vector<uint8_t> d(4096 + 64);
  for (uint8_t& b : d) b = static_cast<uint8_t>(rng());
  const auto bitwise = [](const uint8_t* p, size_t n, uint32_t c) {
    c = ~c;
    while (n--) {
      c ^= *p++;
      for (int k = 0; k < 8; ++k) c = (c & 1) ? 0xEDB88320u ^ (c >> 1) : c >> 1;
    }
    return ~c;
  };
  CHECK(sure::crc32("123456789", 9) == 0xCBF43926u);
  int ran = 0;
  for (const auto& v : sure::Crc32Variants()) {
    if (!sure::kernels::runnable(v.info)) continue;
    ++ran;
    CAPTURE(v.info.name);
    for (size_t off = 0; off < 17; ++off)
      for (size_t n = 0; n <= 4096; n += (n < 600 ? 1 : 61)) {
        CAPTURE(off);
        CAPTURE(n);
        REQUIRE(~v.fn(d.data() + off, n, ~0x1234u) == bitwise(d.data() + off, n, 0x1234u));
      }
  }
  CHECK(ran >= 1);
}

TEST_CASE("round 3, defect 15: a PFM with bytes after its data is refused, naming the file") {
  const fs::path dir = sure::test::tmp_dir("parsers_round3_pfm");
  const std::vector<float> px(6, 1.5f);
  const std::string path = (dir / "d.pfm").string();
  REQUIRE(sure::core::WritePfm(path, px.data(), 3, 2, 1).ok());
  sure::core::ImageF img;
  REQUIRE(sure::core::ReadPfm(path, &img).ok());
  std::ofstream(path, std::ios::app) << "x";
  const sure::core::Status st = sure::core::ReadPfm(path, &img);
  CHECK(!st.ok());
  CHECK(st.message().find(path) != std::string::npos);
  CHECK(st.message().find("trailing bytes") != std::string::npos);
}

namespace {

// The message of reading `text` as a PLY file ("" when it reads).
std::string PlyError(const fs::path& dir, const std::string& text) {
  const fs::path p = dir / "x.ply";
  std::ofstream(p, std::ios::binary) << text;
  sure::core::PointCloud pc;
  return sure::core::ReadPly(p.string(), &pc).message();
}

// A PNG of the given chunks (each CRC computed), after the signature.
std::string Png(const std::vector<std::pair<std::string, std::string>>& chunks) {
  std::string out = "\x89PNG\r\n\x1a\n";
  const auto be32 = [](uint32_t v) {
    return std::string{char(v >> 24), char(v >> 16), char(v >> 8), char(v)};
  };
  for (const auto& [type, data] : chunks) {
    const std::string td = type + data;
    out += be32(uint32_t(data.size())) + td + be32(sure::crc32(td.data(), td.size()));
  }
  return out;
}

std::string Ihdr(uint32_t w, uint32_t h) {
  std::string d(13, '\0');
  for (int k = 0; k < 4; ++k) d[k] = char(w >> (24 - 8 * k)), d[4 + k] = char(h >> (24 - 8 * k));
  d[8] = 8;  // bit depth
  d[9] = 2;  // RGB
  return d;
}

}  // namespace

TEST_CASE("round 3, defects 14 and 15: a PLY header: format first and 1.0, each property and element once") {
  const fs::path dir = sure::test::tmp_dir("parsers_round3_ply");
  const std::string props = "property float x\nproperty float y\nproperty float z\n";
  const std::string ok =
      "ply\nformat ascii 1.0\ncomment c\nelement vertex 1\n" + props + "end_header\n1 2 3\n";
  CHECK(PlyError(dir, ok).empty());
  CHECK(PlyError(dir, "ply\r\nformat ascii 1.0\r\nelement vertex 1\r\n" + props + "end_header\n1 2 3\n")
            .empty());
  const std::vector<std::pair<std::string, std::string>> bad = {
      {"ply\nformat ascii 2.0\nelement vertex 1\n" + props, "'format ascii 2.0'"},
      {"ply\nformat ascii\nelement vertex 1\n" + props, "'format ascii'"},
      {"ply\nformat ascii 1.0 x\nelement vertex 1\n" + props, "'format ascii 1.0 x'"},
      {"ply\nelement vertex 1\nformat ascii 1.0\n" + props, "'element' line before the PLY 'format' line"},
      {"ply\ncomment c\nelement vertex 1\n" + props, "before the PLY 'format' line"},
      {"ply\nformat ascii 1.0\nformat ascii 1.0\nelement vertex 1\n" + props, "'format' given twice"},
      {"ply\nformat ascii 1.0\nelement vertex 1\n" + props + "property float x\n", "'x' declared twice"},
      {"ply\nformat ascii 1.0\nelement vertex 1\n" + props + "element vertex 1\n", "two 'vertex' elements"},
      {"ply\nformat ascii 1.0\nelement vertex\n" + props, "malformed element line"},
      {"ply\nformat ascii 1.0\nelement vertex -1\n" + props, "malformed element line"},
      {"ply\nformat ascii 1.0\nelement vertex 1e3\n" + props, "malformed element line 'element vertex 1e3'"},
      {"ply\nformat ascii 1.0\nelement vertex 1\n" + props + "property float\n", "malformed property line"},
      {"ply\nformat ascii 1.0\nelement vertex 1\n" + props + "property float w v\n",
       "malformed property line"},
      {"ply\nformat ascii 1.0\nelement vertex 1\n" + props + "vertex_count 3\n", "unknown PLY header line"},
      {"ply\nformat ascii 1.0\nelement vertex 1\n" + props + "prop\xff\x01 float q\n",
       "'prop\\xff\\x01 float q'"},
      {"plyx\nformat ascii 1.0\nelement vertex 1\n" + props, "not a PLY file"},
  };
  for (const auto& [header, want] : bad) {
    const std::string msg = PlyError(dir, header + "end_header\n1 2 3\n");
    CAPTURE(header);
    CAPTURE(msg);
    CHECK(msg.find((dir / "x.ply").string()) != std::string::npos);
    CHECK(msg.find(want) != std::string::npos);
  }
}

TEST_CASE("round 3, defects 10 and 14: pose files refuse translations beyond 1e8 m; a denormal is a number") {
  const fs::path dir = sure::test::tmp_dir("parsers_round3_poses");
  const auto write = [&](const char* name, const std::string& text) {
    std::ofstream(dir / name) << text;
    return (dir / name).string();
  };
  sure::core::Trajectory t;
  const std::string far = write("far.tum", "0 0 0 0 0 0 0 1\n1 1e200 0 0 0 0 0 1\n");
  const sure::core::Status a = sure::core::ReadTumTrajectory(far, &t);
  CHECK(a.message().find(far + ":2: translation 1e+200 beyond 1e+08 m") != std::string::npos);
  const std::string edge =
      write("edge.tum", "0 0 0 -1e8 0 0 0 1\n1 1e-320 0 0 0 0 0 1\n2 5.4e6 4.5e5 30 0 0 0 1\n");
  REQUIRE(sure::core::ReadTumTrajectory(edge, &t).ok());
  CHECK(t.poses[1].translation().x() > 0);       // the denormal kept
  CHECK(t.poses[2].translation().x() == 5.4e6);  // UTM-style coordinates are poses too
  const std::string kitti = write("far.kitti", "1 0 0 0 0 1 0 0 0 0 1 -2e8\n");
  CHECK(sure::core::ReadKittiTrajectory(kitti, &t).message().find(kitti + ":1: translation") !=
        std::string::npos);
  CHECK(sure::core::ReadTumTrajectory(write("huge.tum", "0 1e999 0 0 0 0 0 1\n"), &t)
            .message()
            .find("is not a number") != std::string::npos);
  sure::core::G2oFile g;
  const std::string v = "VERTEX_SE3:QUAT 0 0 0 0 0 0 0 1\nVERTEX_SE3:QUAT 1 ";
  const std::string e = "EDGE_SE3:QUAT 0 1 1 0 0 0 0 0 1 1 0 0 0 0 0 1 0 0 0 0 1 0 0 0 1 0 0 1 0 1\n";
  CHECK(sure::core::ReadG2o(write("d.g2o", v + "1e-320 0 0 0 0 0 1\n" + e), &g).ok());
  const sure::core::Status far_g = sure::core::ReadG2o(write("f.g2o", v + "0 3e300 0 0 0 0 1\n" + e), &g);
  CHECK(far_g.message().find("translation 3e+300 beyond") != std::string::npos);
  CHECK(
      sure::core::ReadG2o(write("i.g2o", v + "1e400 0 0 0 0 0 1\n" + e), &g).message().find("not a finite") !=
      std::string::npos);
}

TEST_CASE(
    "round 3, defect 14: safetensors and image messages name the limit, escape bytes, keep stb's reason") {
  std::string st(8, '\0');
  const uint64_t hlen = (uint64_t{16} << 20) + 1;
  std::memcpy(st.data(), &hlen, 8);
  st.resize(8 + hlen + 8, ' ');
  std::vector<sure::wt::SourceTensor> ts;
  const auto read = [&](const std::string& bytes) {
    return sure::wt::read_safetensors(reinterpret_cast<const uint8_t*>(bytes.data()), bytes.size(), &ts)
        .message();
  };
  CHECK(read(st).find("exceeds the 16777216-byte (16 MiB) header limit") != std::string::npos);
  const std::string json = R"({"w":{"dtype":"F32\u0000x","shape":[1],"data_offsets":[0,4]}})";
  std::string dt(8, '\0');
  const uint64_t jl = json.size();
  std::memcpy(dt.data(), &jl, 8);
  dt += json + std::string(4, '\0');
  CHECK(read(dt).find("dtype \"F32\\x00x\" is not supported") != std::string::npos);

  sure::ImageU8 img;
  const auto decode = [&](const std::string& bytes) {
    return sure::decode_image(reinterpret_cast<const uint8_t*>(bytes.data()), bytes.size(), "f.png", &img)
        .message();
  };
  const std::string bomb = Png({{"IHDR", Ihdr(20000, 20000)}, {"IEND", ""}});
  CHECK(decode(bomb).find("PNG header refused by the decoder: too large") != std::string::npos);
  const fs::path dir = sure::test::tmp_dir("parsers_round3_png");
  std::ofstream(dir / "bomb.png", std::ios::binary) << bomb;
  sure::core::ImageInfo info;
  CHECK(sure::core::ReadImageInfo((dir / "bomb.png").string(), &info).message().find("too large") !=
        std::string::npos);
  const std::string chunk = Png({{"IHDR", Ihdr(4, 4)}, {std::string("ID\xff\x01", 4), "x"}, {"IEND", ""}});
  const std::string m = decode(chunk);
  CAPTURE(m);
  CHECK(m.find("ID\\xff\\x01 PNG chunk not known") != std::string::npos);
  CHECK(m.find('\xff') == std::string::npos);
  CHECK(sure::printable(std::string("a\\b\n\0", 5)) == "a\\x5cb\\x0a\\x00");
  CHECK(sure::core::Printable(std::string("a\\b\n\0", 5)) == "a\\x5cb\\x0a\\x00");
}
