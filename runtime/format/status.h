// Recoverable failures: a returned Status whose message names the thing and what was expected. The library
// never exits; apps/ turn a failed Status into one line on stderr and an exit code. Broken invariants use
// SURE_CHECK.
//
// surecore (which never depends on runtime/) returns its own status of the same shape (surecore/status.h);
// it converts to this one implicitly, message unchanged, so a caller of both layers speaks one vocabulary and
// never converts by hand.
#pragma once

#include <concepts>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <string_view>
#include <type_traits>
#include <utility>

namespace sure {

class Status;

// Another layer's status: ok() and message(), not this Status itself.
template <class S>
concept ForeignStatus = !std::is_same_v<std::remove_cvref_t<S>, Status> && requires(const S& s) {
  { s.ok() } -> std::convertible_to<bool>;
  { s.message() } -> std::convertible_to<std::string>;
};

class [[nodiscard]] Status {
 public:
  Status() = default;
  template <ForeignStatus S>
  Status(const S& other) : failed_(!other.ok()), message_(other.ok() ? std::string() : other.message()) {}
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
std::string strformat(const char* fmt, ...) __attribute__((format(printf, 1, 2)));

// Bytes from a file, quoted in a message: printable ASCII as is, a backslash and every other byte as \xHH.
std::string printable(std::string_view bytes);

}  // namespace sure

// Invariant check: prints file:line and the condition, then aborts. Not for user input.
#define SURE_CHECK(cond)                                                                     \
  do {                                                                                       \
    if (!(cond)) {                                                                           \
      std::fprintf(stderr, "%s:%d: internal check failed: %s\n", __FILE__, __LINE__, #cond); \
      std::abort();                                                                          \
    }                                                                                        \
  } while (0)

#define SURE_RETURN_IF_ERROR(expr) \
  do {                             \
    ::sure::Status _st = (expr);   \
    if (!_st.ok()) return _st;     \
  } while (0)
