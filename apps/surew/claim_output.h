// What `surew convert` and `surew random` do before writing OUT.
#pragma once

#include <cstdio>
#include <string>

#include "apps/signals.h"
#include "weights_tools/convert.h"

namespace sure::cli {

// OUT can be written (weights_tools check_output) and `lock` holds it, so a second surew writing OUT is
// refused; false after printing the one-line error "surew CMD: ...".
inline bool claim_output(const char* cmd, const std::string& out, OutputLock* lock) {
  std::string error;
  if (const Status c = wt::check_output(out); !c.ok())
    error = c.message();
  else
    error = lock->Acquire(out);
  if (!error.empty()) std::fprintf(stderr, "surew %s: %s\n", cmd, error.c_str());
  return error.empty();
}

}  // namespace sure::cli
