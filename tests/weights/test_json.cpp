#include <doctest/doctest.h>

#include "runtime/format/json.h"

using namespace sure;

TEST_CASE("json: values") {
  JsonValue v;
  REQUIRE(
      json_parse(
          R"( {"a":[1,-2,3.5e2,true,false,null],"b":{"c":"x\"y\u00e9\ud83d\ude00"},"n":9007199254740993} )",
          &v)
          .ok());
  REQUIRE(v.is_object());
  const JsonValue* a = v.find("a");
  REQUIRE(a);
  REQUIRE(a->items().size() == 6);
  CHECK(a->items()[0].is_int());
  CHECK(a->items()[1].as_int() == -2);
  CHECK(!a->items()[2].is_int());
  CHECK(a->items()[2].as_double() == 350.0);
  CHECK(a->items()[3].as_bool());
  CHECK(a->items()[5].is_null());
  CHECK(v.find("b")->find("c")->as_string() == "x\"y\xc3\xa9\xf0\x9f\x98\x80");
  CHECK(v.find("n")->as_int() == 9007199254740993LL);  // exact beyond 2^53
  CHECK(json_quote("a\"\\\n\x01") == "\"a\\\"\\\\\\n\\u0001\"");
}

TEST_CASE("json: strict rejections") {
  JsonValue v;
  for (const char* bad : {"",          "{",     "[1,]",    "{\"a\":1,}",  "{\"a\":1,\"a\":2}",
                          "01",        "1.",    "-",       "NaN",         "'a'",
                          "{\"a\" 1}", "[1 2]", "\"\\x\"", "\"\\ud800\"", "\"a\nb\"",
                          "tru",       "1e999", "{} x",    "\"\xff\"",    "\"\xc0\xaf\"",
                          "/*c*/1"}) {
    CAPTURE(bad);
    CHECK(!json_parse(bad, &v).ok());
  }
  std::string deep(100, '[');
  deep += std::string(100, ']');
  const Status s = json_parse(deep, &v);
  CHECK(!s.ok());
  CHECK(s.message().find("nesting") != std::string::npos);
}
