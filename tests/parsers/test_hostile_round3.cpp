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
#include <filesystem>
#include <fstream>
#include <limits>
#include <random>
#include <vector>

#include "runtime/format/crc32.h"
#include "runtime/format/mapped_file.h"
#include "runtime/image/y4m.h"
#include "surecore/eval/eval_ate.h"
#include "surecore/io/atomic_file.h"
#include "surecore/io/g2o_io.h"
#include "surecore/io/image_io.h"
#include "tests/test_support.h"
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
