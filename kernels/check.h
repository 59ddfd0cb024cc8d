// The one precondition check of the kernels. A violated precondition is the caller's bug (a null pointer, a
// negative size, a matrix the variant cannot read): the call throws std::invalid_argument with the message
// "sure::kernels::KERNEL: WHAT" before touching any output, so a command fails with that one line (inside a
// parallel region the throw ends the process, with the same message). Every kernel family uses it.
#pragma once

#include <stdexcept>
#include <string>

namespace sure::kernels {

[[noreturn]] inline void precondition_failed(const char* kernel, const std::string& what) {
  throw std::invalid_argument(std::string("sure::kernels::") + kernel + ": " + what);
}

// Throws (above) unless `ok`; `what` is a literal, so the check costs a branch.
inline void check(bool ok, const char* kernel, const char* what) {
  if (!ok) [[unlikely]]
    precondition_failed(kernel, what);
}

}  // namespace sure::kernels
