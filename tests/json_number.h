// Reading numbers back from the JSON the commands print or write, one way for every suite.
#pragma once

#include <cmath>
#include <string>
#include <string_view>

#include "runtime/format/json.h"

namespace sure::test {

// Number member of a JSON object (NaN when absent or not a number).
inline double json_number(const JsonValue& v, const char* key) {
  const JsonValue* x = v.find(key);
  return x && x->is_number() ? x->as_double() : std::nan("");
}

// The same from the text of a JSON object (NaN too when the text does not parse).
inline double json_number(std::string_view json, const char* key) {
  JsonValue v;
  return json_parse(json, &v).ok() ? json_number(v, key) : std::nan("");
}

}  // namespace sure::test
