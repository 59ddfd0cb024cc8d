// A very small valid architecture for file-level tests (≈0.7 M parameters).
#pragma once

#include "runtime/format/arch.h"

namespace sure::test {

inline Arch small_arch() {
  Arch a;
  const char* json = R"({"embed_dim":64,"depth":4,"selected_layers":[0,1,2,3],"img_size":28,
    "dino":{"depth":1},"camera_head":{"trunk_depth":1},"dpt":{"features":8,"out_channels":[8,8,16,16]}})";
  const Status s = arch_from_json(json, &a);
  SURE_CHECK(s.ok() && validate_arch(a).ok());
  return a;
}

}  // namespace sure::test
