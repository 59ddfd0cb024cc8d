// Large buffers on transparent huge pages. With THP in "madvise" mode (the Debian default) anonymous memory
// gets 2 MiB pages only where asked: for the packed weights and the KV cache that cuts the first-touch page
// faults 512-fold (their cost: docs/performance/zen3.md) and the TLB misses of streaming them (a KV row of one
// head sits in its own 4 KiB page, every 4 KiB of the token stride). Buffers below 2 MiB, and the tail of a
// buffer beyond its last whole 2 MiB page, stay on ordinary pages. The memory is uninitialised.
#pragma once

#include <cstddef>
#include <memory>

namespace sure::kernels {

void* huge_alloc(size_t bytes);  // 64-byte aligned (2 MiB aligned when bytes >= 2 MiB); null on failure
void huge_free(void* p);

struct HugeFree {
  void operator()(void* p) const { huge_free(p); }
};
template <class T>
using HugeBuffer = std::unique_ptr<T[], HugeFree>;

template <class T>
HugeBuffer<T> make_huge_buffer(size_t count) {
  return HugeBuffer<T>(static_cast<T*>(huge_alloc(count * sizeof(T))));
}

}  // namespace sure::kernels
