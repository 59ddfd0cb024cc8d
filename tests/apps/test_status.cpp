// The apps speak one error vocabulary: surecore's status converts to runtime's sure::Status where it is
// returned, message unchanged (runtime/format/status.h).
#include <doctest/doctest.h>

#include "runtime/format/status.h"
#include "surecore/status.h"

namespace {

sure::Status Forward(const sure::core::Status& st) {
  SURE_RETURN_IF_ERROR(st);
  return sure::Status::Ok();
}

}  // namespace

TEST_CASE("surecore's Status converts to sure::Status, message unchanged") {
  const sure::Status ok = sure::core::Status::Ok();
  CHECK(ok.ok());
  CHECK(ok.message().empty());
  const sure::Status failed = sure::core::Status::Error("depth.png: not a 16-bit PNG");
  CHECK_FALSE(failed.ok());
  CHECK(failed.message() == "depth.png: not a 16-bit PNG");
  CHECK(Forward(sure::core::Status::Ok()).ok());
  CHECK(Forward(sure::core::Status::Error("short file")).message() == "short file");
}
