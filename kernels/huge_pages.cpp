#include "kernels/huge_pages.h"

#include <sys/mman.h>

#include <algorithm>
#include <cstdlib>

namespace sure::kernels {

void* huge_alloc(size_t bytes) {
  constexpr size_t kHuge = size_t{2} << 20;
  if (bytes < kHuge) return std::aligned_alloc(64, (std::max<size_t>(bytes, 1) + 63) / 64 * 64);
  const size_t rounded = (bytes + kHuge - 1) / kHuge * kHuge;
  void* p = std::aligned_alloc(kHuge, rounded);
#if defined(MADV_HUGEPAGE)
  // Advisory: without THP the pages stay 4 KiB. Only the 2 MiB pages the buffer fills: a partial last one
  // would be made resident whole once touched (up to 2 MiB of RSS per buffer for nothing), so the tail
  // stays on 4 KiB pages.
  if (p) madvise(p, bytes / kHuge * kHuge, MADV_HUGEPAGE);
#endif
  return p;
}

void huge_free(void* p) {
  std::free(p);
}

}  // namespace sure::kernels
