// DPT depth head against the official model on the golden case lingbot-tiny-a: the collected aggregator
// outputs of frames 0 and 11 (expected.safetensors, frameF.agg_out.0..3) through our DptHead must reproduce
// depth[F] and depth_conf[F] to max|Δ|/max|ref| <= 1e-4, at every ISA level the host runs, and 1 vs 2 threads
// bit-identically. The weights go through the real path: golden .pt -> convert_checkpoint -> .surew ->
// WeightsFile -> DptHead.
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <map>
#include <string>
#include <vector>

#include "kernels/cpu.h"
#include "runtime/format/arch.h"
#include "runtime/format/weights_file.h"
#include "runtime/network/dpt_head.h"
#include "runtime/network/tensor_loader.h"
#include "tests/runtime/golden_heads.h"
#include "tests/test_support.h"

using namespace sure;

namespace {
constexpr double kDptTolerance = 1e-4;  // max|Δ| / max|ref|, the acceptance bound
}  // namespace

TEST_CASE("dpt: golden frames 0 and 11 reproduce depth and depth_conf, every ISA, 1 and 2 threads") {
  if (!test::have_shared("golden/lingbot-tiny-a/expected.safetensors")) return;
  const WeightsFile* wf = test::tiny_heads_weights(false);
  REQUIRE(wf);
  DptHead head;
  Status st = DptHead::load(*wf, "depth_head.", wf->arch(), &head);
  REQUIRE_MESSAGE(st.ok(), st.message());
  const DptConfig& c = head.config();
  CHECK(c.dim_in == 256);
  CHECK(c.features == 32);
  CHECK(c.out_channels == std::array<int, 4>{32, 64, 96, 96});

  test::ExpectedTensors e;
  REQUIRE(e.open((test::shared_dir() / "golden/lingbot-tiny-a/expected.safetensors").string()));
  std::vector<int64_t> dshape;
  const std::vector<float> depth_all = e.get("depth", &dshape), conf_all = e.get("depth_conf");
  REQUIRE(dshape.size() == 3);
  const int H = int(dshape[1]), W = int(dshape[2]);
  const int ph = H / c.patch_size, pw = W / c.patch_size;
  const size_t hw = size_t(H) * W;

  const kernels::Isa saved = kernels::active_isa();
  for (int frame : {0, 11}) {
    char key[32];
    std::vector<std::vector<float>> layers(4);
    for (int k = 0; k < 4; ++k) {
      std::snprintf(key, sizeof key, "frame%03d.agg_out.%d", frame, k);
      std::vector<int64_t> s;
      layers[k] = e.get(key, &s);
      REQUIRE(s == std::vector<int64_t>{c.patch_start + ph * pw, c.dim_in});
    }
    const float* lp[4] = {layers[0].data(), layers[1].data(), layers[2].data(), layers[3].data()};
    const float* ref_d = depth_all.data() + size_t(frame) * hw;
    const float* ref_c = conf_all.data() + size_t(frame) * hw;
    for (kernels::Isa isa :
         {kernels::Isa::scalar, kernels::Isa::avx2, kernels::Isa::avx512, kernels::Isa::neon}) {
      if (!kernels::isa_available(isa)) continue;
      REQUIRE(kernels::set_isa(isa));
      CAPTURE(frame);
      CAPTURE(kernels::isa_name(isa));
      DptWorkspace ws;
      std::vector<float> d1(hw), c1(hw), d2(hw), c2(hw);
      head.forward(lp, ph, pw, ws, d1.data(), c1.data(), 1);
      head.forward(lp, ph, pw, ws, d2.data(), c2.data(), 2);  // reused workspace, 2 threads
      const double ed = test::rel_err(d1.data(), ref_d, hw), ec = test::rel_err(c1.data(), ref_c, hw);
      std::printf("dpt frame %2d %-6s: depth rel err %.3g, conf rel err %.3g (workspace %.1f MB)\n", frame,
                  kernels::isa_name(isa), ed, ec, double(ws.bytes()) / 1e6);
      CHECK(ed <= kDptTolerance);
      CHECK(ec <= kDptTolerance);
      CHECK(std::memcmp(d1.data(), d2.data(), hw * sizeof(float)) == 0);
      CHECK(std::memcmp(c1.data(), c2.data(), hw * sizeof(float)) == 0);
    }
  }
  kernels::set_isa(saved);
}

TEST_CASE("dpt: a wrong-architecture or incomplete weights source is a clear error") {
  if (!test::have_shared("golden/lingbot-tiny-a/expected.safetensors")) return;
  const WeightsFile* wf = test::tiny_heads_weights(false);
  REQUIRE(wf);
  DptHead head;
  Arch arch = wf->arch();
  arch.embed_dim = 64;  // tokens would be 128 wide
  Status st = DptHead::load(*wf, "depth_head.", arch, &head);
  CHECK_FALSE(st.ok());
  CHECK(st.message().find("depth_head.norm.weight") != std::string::npos);
  arch = wf->arch();
  arch.dpt.features = 64;
  st = DptHead::load(*wf, "depth_head.", arch, &head);
  CHECK_FALSE(st.ok());
  st = DptHead::load(*wf, "no_such_head.", wf->arch(), &head);
  CHECK_FALSE(st.ok());
  CHECK(st.message().find("no_such_head.norm.weight") != std::string::npos);
  CHECK_FALSE(head.loaded());
  // A source missing one tensor names it.
  TensorSource holed = tensor_source(*wf);
  holed.find = [&](std::string_view n) {
    return n == "depth_head.scratch.refinenet2.resConfUnit1.conv2.bias" ? nullptr : wf->find(n);
  };
  TensorLoader ld(holed, wf->arch());
  st = DptHead::load(ld, "depth_head.", wf->arch(), &head);
  CHECK_FALSE(st.ok());
  CHECK(st.message().find("refinenet2.resConfUnit1.conv2.bias") != std::string::npos);
}

TEST_CASE(
    "dpt: a token row stride wider than dim_in gives the same result; workspace reuse across resolutions") {
  if (!test::have_shared("golden/lingbot-tiny-a/expected.safetensors")) return;
  const WeightsFile* wf = test::tiny_heads_weights(false);
  REQUIRE(wf);
  DptHead head;
  REQUIRE(DptHead::load(*wf, "depth_head.", wf->arch(), &head).ok());
  const DptConfig& c = head.config();
  test::ExpectedTensors e;
  REQUIRE(e.open((test::shared_dir() / "golden/lingbot-tiny-a/expected.safetensors").string()));
  const int ph = 12, pw = 16, P = c.patch_start + ph * pw;
  const int64_t ld = c.dim_in + 24;
  std::vector<std::vector<float>> dense(4), wide(4);
  for (int k = 0; k < 4; ++k) {
    dense[k] = e.get("frame011.agg_out." + std::to_string(k));
    wide[k].assign(size_t(P) * ld, 1e30f);  // padding that must never be read
    for (int t = 0; t < P; ++t)
      std::copy(dense[k].begin() + int64_t(t) * c.dim_in, dense[k].begin() + int64_t(t + 1) * c.dim_in,
                wide[k].begin() + t * ld);
  }
  const float* ld0[4] = {dense[0].data(), dense[1].data(), dense[2].data(), dense[3].data()};
  const float* ldw[4] = {wide[0].data(), wide[1].data(), wide[2].data(), wide[3].data()};
  const size_t hw = size_t(14 * ph) * 14 * pw;
  std::vector<float> d0(hw), c0(hw), d1(hw), c1(hw);
  DptWorkspace ws;
  head.forward(ld0, ph, pw, ws, d0.data(), c0.data(), 2);
  // A smaller resolution in between (the top-left 6×8 patches as a frame of its own), then back.
  std::vector<float> small(d0.size()), smallc(d0.size());
  head.forward(ld0, 6, 8, ws, small.data(), smallc.data(), 2);
  head.forward(ldw, ph, pw, ws, d1.data(), c1.data(), 2, ld);
  CHECK(std::memcmp(d0.data(), d1.data(), hw * sizeof(float)) == 0);
  CHECK(std::memcmp(c0.data(), c1.data(), hw * sizeof(float)) == 0);
  CHECK(head.flops(ph, pw) > 0);
  std::printf("dpt tiny-a at 168x224: %.3f GFLOP per frame\n", double(head.flops(ph, pw)) / 1e9);
}
