// What the mutation-fuzz suites share (tests/parsers/test_parsers_fuzz.cpp: text and image readers;
// tests/weights/test_fuzz.cpp: checkpoints and .surew): the iteration count and the generator. Each suite
// keeps its own mutation operators, tuned to its formats.
#pragma once

#include <cstddef>
#include <cstdint>
#include <cstdlib>

namespace sure::test {

// Iterations per target: $SURE_FUZZ_ITERS, default 300.
inline int fuzz_iterations() {
  const char* e = std::getenv("SURE_FUZZ_ITERS");
  const int n = e ? std::atoi(e) : 0;
  return n > 0 ? n : 300;
}

// splitmix64: a seeded, platform-independent stream (so a failing input is reproducible anywhere).
struct FuzzRng {
  uint64_t s;
  uint64_t next() {
    uint64_t z = (s += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
  }
  size_t below(size_t n) { return n ? static_cast<size_t>(next() % n) : 0; }
};

}  // namespace sure::test
