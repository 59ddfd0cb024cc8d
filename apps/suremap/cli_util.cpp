#include "apps/suremap/cli_util.h"

#include <cmath>
#include <cstdio>

#include "apps/suremap/file_formats.h"
#include "runtime/json.h"

namespace sure::app {

bool ParseInt(const std::string& s, long lo, long hi, int* out) {
  try {
    size_t used = 0;
    const long v = std::stol(s, &used);
    if (used != s.size() || v < lo || v > hi) return false;
    *out = static_cast<int>(v);
    return true;
  } catch (...) {
    return false;
  }
}

bool ParseDouble(const std::string& s, double lo, double hi, double* out) {
  try {
    size_t used = 0;
    const double v = std::stod(s, &used);
    if (used != s.size() || !std::isfinite(v) || v < lo || v > hi) return false;
    *out = v;
    return true;
  } catch (...) {
    return false;
  }
}

int UsageError(const char* command, const std::string& message) {
  std::fprintf(stderr, "suremap %s: %s\n", command, message.c_str());
  return 2;
}

int Fail(const char* command, const Status& st) {
  std::fprintf(stderr, "suremap %s: %s\n", command, st.message().c_str());
  return 1;
}

int BadInput(const char* command, const Status& st) {
  std::fprintf(stderr, "suremap %s: %s\n", command, st.message().c_str());
  return 2;
}

std::string ReportCommand(const std::string& report_path) {
  std::string text;
  if (!ReadFile(report_path, &text).ok()) return "";
  JsonValue v;
  if (!json_parse(text, &v).ok() || !v.is_object()) return "";
  const JsonValue* c = v.find("command");
  return c && c->is_string() ? c->as_string() : "";
}

}  // namespace sure::app
