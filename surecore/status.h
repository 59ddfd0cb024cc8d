// Recoverable failures in surecore: a returned Status whose message names the thing and what was expected.
// surecore never depends on runtime/, so it carries its own (same shape as runtime/format/status.h's
// sure::Status); apps/ print message() and pick the exit code. Broken invariants use assert-style checks, not
// Status.
#pragma once

#include <cstdarg>
#include <cstdio>
#include <string>
#include <utility>

namespace sure::core {

class [[nodiscard]] Status {
 public:
  Status() = default;
  static Status Ok() { return {}; }
  static Status Error(std::string message) { return Status(std::move(message)); }
  bool ok() const { return !failed_; }
  const std::string& message() const { return message_; }

 private:
  explicit Status(std::string m) : failed_(true), message_(std::move(m)) {}
  bool failed_ = false;
  std::string message_;
};

// printf-style message builder for Status::Error.
inline std::string strformat(const char* fmt, ...) __attribute__((format(printf, 1, 2)));
inline std::string strformat(const char* fmt, ...) {
  va_list args, copy;
  va_start(args, fmt);
  va_copy(copy, args);
  const int n = std::vsnprintf(nullptr, 0, fmt, copy);
  va_end(copy);
  std::string out(n > 0 ? static_cast<size_t>(n) : 0, '\0');
  if (n > 0) std::vsnprintf(out.data(), out.size() + 1, fmt, args);
  va_end(args);
  return out;
}

}  // namespace sure::core

#define SURE_CORE_RETURN_IF_ERROR(expr) \
  do {                                  \
    ::sure::core::Status _st = (expr);  \
    if (!_st.ok()) return _st;          \
  } while (0)
