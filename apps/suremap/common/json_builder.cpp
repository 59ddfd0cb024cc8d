#include "apps/suremap/common/json_builder.h"

#include <cmath>
#include <cstdio>

#include "runtime/format/json.h"

namespace sure::app {

std::string JsonNumber(double v) {
  if (!std::isfinite(v)) return "null";
  char b[40];
  std::snprintf(b, sizeof b, "%.9g", v);
  return b;
}

void Json::key(const std::string& k) {
  if (!body_.empty()) body_ += ",";
  body_ += json_quote(k) + ":";
}
Json& Json::num(const std::string& k, double v) {
  key(k);
  body_ += JsonNumber(v);
  return *this;
}
Json& Json::integer(const std::string& k, long long v) {
  key(k);
  body_ += std::to_string(v);
  return *this;
}
Json& Json::str(const std::string& k, const std::string& v) {
  key(k);
  body_ += json_quote(v);
  return *this;
}
Json& Json::boolean(const std::string& k, bool v) {
  key(k);
  body_ += v ? "true" : "false";
  return *this;
}
Json& Json::raw(const std::string& k, const std::string& v) {
  key(k);
  body_ += v;
  return *this;
}

std::string JsonArray(const std::vector<std::string>& items) {
  std::string s = "[";
  for (size_t i = 0; i < items.size(); ++i) s += (i ? "," : "") + items[i];
  return s + "]";
}

}  // namespace sure::app
