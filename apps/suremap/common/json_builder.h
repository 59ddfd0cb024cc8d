// A tiny JSON builder for report.json and the sources' descriptions (objects written in insertion order).
#pragma once

#include <string>
#include <vector>

namespace sure::app {

class Json {
 public:
  Json& num(const std::string& key, double v);
  Json& integer(const std::string& key, long long v);
  Json& str(const std::string& key, const std::string& v);
  Json& boolean(const std::string& key, bool v);
  Json& raw(const std::string& key, const std::string& json);  // an already encoded value
  std::string done() const { return "{" + body_ + "}"; }

 private:
  void key(const std::string& k);
  std::string body_;
};
std::string JsonArray(const std::vector<std::string>& items);
std::string JsonNumber(double v);  // null for non-finite

}  // namespace sure::app
