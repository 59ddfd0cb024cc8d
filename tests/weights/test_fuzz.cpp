// Bounded mutation fuzzing of the checkpoint readers (zip, pickle, safetensors) and the .surew loader: bit
// flips, byte overwrites, truncations, insertions/deletions and splices of the golden files, biased toward
// their structural parts. Each input must either parse (then every tensor is gathered, touching every byte it
// claims) or fail with a one-line error; crashes and sanitizer reports are the failures this looks for.
// SURE_FUZZ_ITERS scales the iteration count (default 300 per target).
#include <doctest/doctest.h>

#include <cstdlib>

#include "runtime/format/weights_file.h"
#include "tests/fuzz_support.h"
#include "tests/weights/small_arch.h"
#include "tests/weights/weights_test_util.h"
#include "weights_tools/checkpoint.h"
#include "weights_tools/pickle_reader.h"
#include "weights_tools/random_weights.h"

using namespace sure;

namespace {

using Rng = sure::test::FuzzRng;

// A position: with probability 3/4 inside [lo, hi) (the structural region), else anywhere.
size_t pick(Rng& r, size_t size, size_t lo, size_t hi) {
  if (hi > lo && r.below(4) != 0) return lo + r.below(hi - lo);
  return r.below(size);
}

std::string mutate(const std::string& in, const std::string& donor, Rng& r, size_t lo, size_t hi) {
  std::string b = in;
  if (b.empty()) return b;
  const int kinds = 1 + static_cast<int>(r.below(3));
  for (int k = 0; k < kinds && !b.empty(); ++k) {
    const size_t p = pick(r, b.size(), lo, std::min(hi, b.size()));
    switch (r.below(7)) {
      case 0:  // bit flips
        for (size_t i = 0, n = 1 + r.below(8); i < n; ++i)
          b[pick(r, b.size(), lo, std::min(hi, b.size()))] ^= char(1 << r.below(8));
        break;
      case 1: {  // interesting byte values
        static const unsigned char vals[] = {0x00, 0xFF, 0x7F, 0x80, 0x01, 0x28, 0x2E, 0x71, 0x58, 0x8A};
        b[p] = static_cast<char>(vals[r.below(sizeof vals)]);
        break;
      }
      case 2:
        b.resize(p);
        break;  // truncation
      case 3:
        b.insert(p, std::string(1 + r.below(16), static_cast<char>(r.next())));
        break;
      case 4:
        b.erase(p, 1 + r.below(16));
        break;
      case 5: {  // splice from the donor
        const size_t n = 1 + r.below(64), from = r.below(donor.size());
        b.replace(p, std::min(n, b.size() - p), donor.substr(from, n));
        break;
      }
      default: {  // a little-endian integer overwrite (lengths, offsets, counts)
        const uint64_t v = r.below(2) ? r.next() : (uint64_t{1} << r.below(64)) - r.below(2);
        for (size_t i = 0, n = size_t{1} << r.below(4); i < n && p + i < b.size(); ++i)
          b[p + i] = static_cast<char>(v >> (8 * i));
        break;
      }
    }
  }
  return b;
}

struct Tally {
  int ok = 0, refused = 0;
};

// Parses a checkpoint from memory; on success gathers every tensor.
void run_checkpoint(const std::string& b, Tally* t) {
  std::vector<wt::SourceTensor> ts;
  const Status s = wt::read_checkpoint_memory(reinterpret_cast<const uint8_t*>(b.data()), b.size(), &ts);
  if (!s.ok()) {
    ++t->refused;
    CHECK(!s.message().empty());
    CHECK(s.message().find('\n') == std::string::npos);
    return;
  }
  ++t->ok;
  std::vector<uint8_t> buf;
  for (const auto& x : ts) {
    buf.resize(static_cast<size_t>(x.numel()) * dtype_size(x.dtype));
    wt::gather(x, buf.data());
  }
}

// data.pkl's position inside a torch zip (for biasing mutations).
std::pair<size_t, size_t> pickle_range(const std::string& zip) {
  wt::ZipArchive z;
  if (!wt::ZipArchive::open(reinterpret_cast<const uint8_t*>(zip.data()), zip.size(), &z).ok()) return {0, 0};
  for (const auto& e : z.entries())
    if (e.name.size() > 9 && e.name.substr(e.name.size() - 9) == "/data.pkl") {
      const uint8_t* p;
      uint64_t n;
      if (z.read(e, &p, &n).ok()) {
        const size_t off = static_cast<size_t>(p - reinterpret_cast<const uint8_t*>(zip.data()));
        return {off, off + n};
      }
    }
  return {0, 0};
}

}  // namespace

TEST_CASE("fuzz: torch zip archives (raw bytes: zip directory, local headers, CRC)") {
  if (!test::have_shared("golden/lingbot-tiny-a/sigma_head/weights.pt")) return;
  const std::string pt = test::read_bytes(test::golden("sigma_head/weights.pt"));
  const auto [plo, phi] = pickle_range(pt);
  REQUIRE(phi > plo);
  Rng r{11};
  Tally t;
  for (int i = 0; i < sure::test::fuzz_iterations(); ++i) {
    // Alternate between the pickle region and the central directory at the end.
    const bool tail = i % 2;
    const size_t lo = tail ? pt.size() - std::min<size_t>(pt.size(), 8000) : 0, hi = tail ? pt.size() : phi;
    run_checkpoint(mutate(pt, pt, r, lo, hi), &t);
  }
  MESSAGE("zip: " << t.ok << " parsed, " << t.refused << " refused");
  CHECK(t.refused > 0);
}

TEST_CASE(
    "fuzz: pickles inside re-zipped archives (valid CRCs, so the pickle and storage checks are reached)") {
  if (!test::have_shared("golden/lingbot-tiny-a/sigma_head/weights.pt")) return;
  auto items = test::unzip(test::read_bytes(test::golden("sigma_head/weights.pt")));
  REQUIRE(!items.empty());
  REQUIRE(items[0].name == "weights/data.pkl");
  const std::string pkl = items[0].data;
  Rng r{12};
  Tally t;
  for (int i = 0; i < sure::test::fuzz_iterations(); ++i) {
    items[0].data = mutate(pkl, pkl, r, 0, pkl.size());
    run_checkpoint(test::make_zip(items), &t);
  }
  MESSAGE("re-zipped pickle: " << t.ok << " parsed, " << t.refused << " refused");
  CHECK(t.refused > 0);
}

TEST_CASE("fuzz: pickle parser alone on the golden state dict") {
  if (!test::have_shared("golden/lingbot-tiny-a/weights.pt")) return;
  const auto items = test::unzip(test::read_bytes(test::golden("weights.pt")));
  REQUIRE(!items.empty());
  const std::string pkl = items[0].data;
  Rng r{13};
  int ok = 0;
  for (int i = 0; i < 4 * sure::test::fuzz_iterations(); ++i) {
    const std::string b = mutate(pkl, pkl, r, 0, pkl.size());
    wt::Pickle p;
    const Status s = wt::parse_pickle(reinterpret_cast<const uint8_t*>(b.data()), b.size(), &p);
    if (s.ok()) {
      ++ok;
      CHECK(p.root < p.objects.size());
    } else {
      CHECK(s.message().find("pickle") != std::string::npos);
    }
  }
  MESSAGE("pickle: " << ok << " of " << 4 * sure::test::fuzz_iterations() << " parsed");
}

TEST_CASE("fuzz: safetensors (header-biased)") {
  if (!test::have_shared("golden/lingbot-tiny-a/sigma_head/weights.safetensors")) return;
  const std::string st = test::read_bytes(test::golden("sigma_head/weights.safetensors"));
  const std::string donor = test::read_bytes(test::golden("weights.safetensors")).substr(0, 100000);
  uint64_t hlen;
  std::memcpy(&hlen, st.data(), 8);
  Rng r{14};
  Tally t;
  for (int i = 0; i < sure::test::fuzz_iterations(); ++i)
    run_checkpoint(mutate(st, donor, r, 0, 8 + hlen), &t);
  MESSAGE("safetensors: " << t.ok << " parsed, " << t.refused << " refused");
  CHECK(t.refused > 0);
}

// A bf16 file, and a q8 file (int8 planes and scales: dtype code 3).
static void fuzz_surew(DType dtype, uint64_t seed) {
  const std::string path = (test::tmp_dir("weights_fuzz") / "small.surew").string();
  REQUIRE(wt::write_random(test::small_arch(), path, dtype, 3).ok());
  const std::string good = test::read_bytes(path);
  uint64_t table_end;
  std::memcpy(&table_end, good.data() + 40, 8);
  uint64_t table_bytes;
  std::memcpy(&table_bytes, good.data() + 48, 8);
  table_end += table_bytes;
  const std::string mpath = (test::tmp_dir("weights_fuzz") / "mutated.surew").string();
  Rng r{seed};
  Tally t;
  const int n = std::max(50, sure::test::fuzz_iterations() / 3);
  for (int i = 0; i < n; ++i) {
    test::write_bytes(mpath, mutate(good, good, r, 0, table_end));
    WeightsFile w;
    const Status s = WeightsFile::open(mpath, &w);
    if (!s.ok()) {
      ++t.refused;
      CHECK(s.message().find('\n') == std::string::npos);
      continue;
    }
    ++t.ok;
    for (const auto& x : w.tensors()) (void)to_f32(x);  // touches every byte of every blob
  }
  MESSAGE(".surew " << std::string(dtype_name(dtype)) << ": " << t.ok << " opened, " << t.refused << " refused");
  CHECK(t.refused > 0);
}

TEST_CASE("fuzz: .surew loader (header and table biased), bf16 and q8 files") {
  fuzz_surew(DType::bf16, 15);
  fuzz_surew(DType::q8, 16);
}
