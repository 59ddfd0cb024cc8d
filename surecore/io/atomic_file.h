// Whole-file reads and atomic writes: output goes to a temporary file beside the target, which is renamed
// over it only when everything was written, so a failure never leaves a half-written file behind.
#pragma once

#include <string>

#include "surecore/status.h"

namespace sure::core {

Status ReadFileToString(const std::string& path, std::string* bytes);
Status WriteFileAtomic(const std::string& path, const std::string& bytes);

}  // namespace sure::core
