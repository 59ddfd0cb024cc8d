// The full-attention window (spec §4 recipe: fresh state, phase 1 with n = W) against the official run over
// the case's window frames (W = 6 > n + k, so a wrong evict-before-attend would show), and a window running
// on another thread while a streaming session uses the same Model.
#include <doctest/doctest.h>

#include <thread>

#include "kernels/cpu.h"
#include "tests/runtime/golden_tiny.h"

namespace sure::test {
namespace {

constexpr double kOutputTol = 1e-4;  // max|Δ| / max|ref|

TEST_CASE("lingbot-tiny-a: full-attention window matches the official run at every ISA and thread count") {
  if (!have_shared(kTinyCase)) return;
  const TinyCase& c = tiny_case();
  REQUIRE_MESSAGE(c.error.empty(), c.error);
  const Model* m = tiny_model(Precision::fp32);
  REQUIRE(m);
  const auto& E = c.expected;
  const kernels::Isa initial = kernels::active_isa();
  for (kernels::Isa isa :
       {kernels::Isa::scalar, kernels::Isa::avx2, kernels::Isa::avx512, kernels::Isa::neon}) {
    if (!kernels::isa_available(isa)) continue;
    REQUIRE(kernels::set_isa(isa));
    CAPTURE(std::string(kernels::isa_name(isa)));
    std::vector<FrameOutput> out1, out2;
    Status st = run_tiny_window(*m, 1, &out1);
    REQUIRE_MESSAGE(st.ok(), st.message());
    REQUIRE(out1.size() == c.window_frames.size());
    const double pose = rel_max_err(gather(out1, [](const FrameOutput& o) { return o.pose_enc; }),
                                    E.at("window_pose_enc").data);
    const double iters = rel_max_err(
        gather(out1, [](const FrameOutput& o) -> const std::vector<float>& { return o.pose_enc_iters; }),
        E.at("window_pose_enc_iters").data);
    const double c2w =
        rel_max_err(gather(out1, [](const FrameOutput& o) { return o.c2w; }), E.at("window_c2w").data);
    const double K =
        rel_max_err(gather(out1, [](const FrameOutput& o) { return o.K; }), E.at("window_intrinsics").data);
    const double depth =
        rel_max_err(gather(out1, [](const FrameOutput& o) -> const std::vector<float>& { return o.depth; }),
                    E.at("window_depth").data);
    const double conf = rel_max_err(
        gather(out1, [](const FrameOutput& o) -> const std::vector<float>& { return o.depth_conf; }),
        E.at("window_depth_conf").data);
    MESSAGE(std::string(kernels::isa_name(isa))
            << " window: pose_enc " << pose << ", iters " << iters << ", c2w " << c2w << ", intrinsics " << K
            << ", depth " << depth << ", depth_conf " << conf);
    CHECK(pose <= kOutputTol);
    CHECK(iters <= kOutputTol);
    CHECK(c2w <= kOutputTol);
    CHECK(K <= kOutputTol);
    CHECK(depth <= kOutputTol);
    CHECK(conf <= kOutputTol);
    st = run_tiny_window(*m, 2, &out2);
    REQUIRE_MESSAGE(st.ok(), st.message());
    bool same = out1.size() == out2.size();
    for (size_t i = 0; same && i < out1.size(); ++i)
      same = out1[i].pose_enc == out2[i].pose_enc && out1[i].depth == out2[i].depth;
    CHECK_MESSAGE(same, "1 and 2 threads differ");
  }
  kernels::set_isa(initial);
}

TEST_CASE("window: runs on another thread while a streaming session continues on the same Model") {
  if (!have_shared(kTinyCase)) return;
  const TinyCase& c = tiny_case();
  REQUIRE_MESSAGE(c.error.empty(), c.error);
  const Model* m = tiny_model(Precision::fp32);
  REQUIRE(m);
  std::vector<FrameOutput> window_out, stream_out;
  Status window_st, stream_st;
  std::thread t([&] { window_st = run_tiny_window(*m, 1, &window_out); });
  stream_st = run_tiny_stream(*m, 1, false, &stream_out);
  t.join();
  REQUIRE_MESSAGE(window_st.ok(), window_st.message());
  REQUIRE_MESSAGE(stream_st.ok(), stream_st.message());
  CHECK(rel_max_err(gather(window_out, [](const FrameOutput& o) { return o.pose_enc; }),
                    c.expected.at("window_pose_enc").data) <= kOutputTol);
  CHECK(rel_max_err(gather(stream_out, [](const FrameOutput& o) { return o.pose_enc; }),
                    c.expected.at("pose_enc").data) <= kOutputTol);
}

}  // namespace
}  // namespace sure::test

namespace sure::test {
namespace {

TEST_CASE(
    "suremap infer: the CLI dump of lingbot-tiny-a (stream + --full-window) matches the official outputs") {
  if (!have_shared(kTinyCase)) return;
  const TinyCase& c = tiny_case();
  REQUIRE_MESSAGE(c.error.empty(), c.error);
  const auto exe = built_tool("suremap");
  if (exe.empty()) return;
  const auto out = tmp_dir("runtime-net") / "infer-dump.safetensors";
  std::filesystem::remove(out);
  std::string window;
  for (int i : c.window_frames) window += (window.empty() ? "" : ",") + std::to_string(i);
  const std::string cmd = exe.string() + " infer --model " + c.surew + " --frames " +
                          (c.dir / "frames").string() + " --width " + std::to_string(c.frames[0].width) +
                          " --scale-frames " + std::to_string(c.n) + " --window " + std::to_string(c.k) +
                          " --keyframe-interval " + std::to_string(c.N) + " --full-window " + window +
                          " --threads 2 --dump " + out.string() + " > /dev/null";
  REQUIRE(std::system(cmd.c_str()) == 0);
  std::map<std::string, GoldenTensor> got;
  std::string err;
  REQUIRE_MESSAGE(read_safetensors(out.string(), &got, &err), err);
  for (const char* name : {"pose_enc", "depth", "depth_conf", "c2w", "intrinsics", "window_pose_enc",
                           "window_depth", "window_depth_conf", "window_c2w", "window_intrinsics"}) {
    CAPTURE(std::string(name));
    REQUIRE(got.count(name));
    CHECK(got.at(name).shape == c.expected.at(name).shape);
    const double e = rel_max_err(got.at(name).data, c.expected.at(name).data);
    MESSAGE("infer dump " << std::string(name) << ": " << e);
    CHECK(e <= kOutputTol);
  }
  // Bad input: an empty folder is one clear error and a non-zero exit.
  const auto empty = tmp_dir("runtime-net-empty");
  const std::string bad = exe.string() + " infer --model " + c.surew + " --frames " + empty.string() +
                          " --dump " + (empty / "x.safetensors").string() + " 2> /dev/null";
  CHECK(std::system(bad.c_str()) != 0);
  CHECK(!std::filesystem::exists(empty / "x.safetensors"));
}

}  // namespace
}  // namespace sure::test
