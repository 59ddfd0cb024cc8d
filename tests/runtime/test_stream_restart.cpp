// The windowed stream (runtime/stream/windowed_stream.h) over restarts on lingbot-tiny-a, and `suremap infer`'s
// dumps over the same restarts, against the windowed behaviour built here from its parts: fresh sessions on the
// overlap and the frames after it, aligned by the official window alignment computed here independently. With
// the case's n = 2, N = 2 and 4 kept frames per session: frames 0..5 are the one session (kept 0, 1, 2, 4);
// frame 6 restarts on the overlap {2, 4} (that session keeps 2, 4, 6, 8 and emits 6..9); frame 10 restarts on
// {6, 8} (emits 10, 11).
#include <doctest/doctest.h>

#include <cstdio>
#include <cstdlib>
#include <fstream>

#include "runtime/stream/windowed_stream.h"
#include "tests/runtime/golden_tiny.h"

namespace sure::test {
namespace {

constexpr int kMaxFrames = 4;
constexpr double kOutputTol = 1e-4;  // max|Δ| / max|ref| against the official outputs (test_stream.cpp)
constexpr double kSameTol = 1e-6;    // the same computation in another order (float rounding)

SessionOptions restart_options(int threads) {
  SessionOptions o = tiny_session_options(threads);
  o.max_frames = kMaxFrames;
  return o;
}

// A fresh session over `frames` (case frame numbers); its outputs by session index.
std::vector<FrameOutput> run_session(const Model& m, const std::vector<int>& frames,
                                     const std::vector<ImageU8>& images) {
  std::unique_ptr<StreamingSession> s;
  REQUIRE(StreamingSession::create(m, images[0].height, images[0].width, restart_options(2), &s).ok());
  std::vector<FrameOutput> out;
  for (int f : frames) REQUIRE(s->push(images[f], &out).ok());
  REQUIRE(s->finish(&out).ok());
  REQUIRE(out.size() == frames.size());
  return out;
}

// The official window alignment of a session's overlap outputs b onto the stream's outputs a (same frames):
// s = lower median of depth_a / depth_b over every pixel, R = R_a R_bᵀ and t = c_a − s R c_b at the last
// frame; then every output of `later` mapped by it (rotation R R_b, centre s R c + t, depth s depth).
double align_and_map(const std::vector<FrameOutput>& a, const std::vector<FrameOutput>& b,
                     std::vector<FrameOutput>* later) {
  std::vector<float> ratio;
  for (size_t k = 0; k < a.size(); ++k)
    for (size_t p = 0; p < a[k].depth.size(); ++p)
      if (std::isfinite(a[k].depth[p]) && std::isfinite(b[k].depth[p]) && std::abs(b[k].depth[p]) > 1e-7f)
        ratio.push_back(a[k].depth[p] / b[k].depth[p]);
  std::sort(ratio.begin(), ratio.end());
  const double s = std::clamp(static_cast<double>(ratio[(ratio.size() - 1) / 2]), 1e-3, 1e3);
  const auto& Pa = a.back().world_c2w;
  const auto& Pb = b.back().world_c2w;
  double R[9], t[3];
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) {
      R[3 * i + j] = 0;
      for (int q = 0; q < 3; ++q) R[3 * i + j] += Pa[4 * i + q] * Pb[4 * j + q];
    }
  for (int i = 0; i < 3; ++i) {
    t[i] = Pa[4 * i + 3];
    for (int q = 0; q < 3; ++q) t[i] -= s * R[3 * i + q] * Pb[4 * q + 3];
  }
  for (FrameOutput& f : *later) {
    const std::array<double, 12> P = f.world_c2w;
    for (int i = 0; i < 3; ++i) {
      for (int j = 0; j < 3; ++j) {
        double v = 0;
        for (int q = 0; q < 3; ++q) v += R[3 * i + q] * P[4 * q + j];
        f.world_c2w[4 * i + j] = v;
      }
      double c = t[i];
      for (int q = 0; q < 3; ++q) c += s * R[3 * i + q] * P[4 * q + 3];
      f.world_c2w[4 * i + 3] = c;
    }
    for (int i = 0; i < 12; ++i) f.c2w[i] = static_cast<float>(f.world_c2w[i]);
    for (float& d : f.depth) d = static_cast<float>(d * s);
  }
  return s;
}

struct Reference {
  std::vector<FrameOutput> frames;  // the windowed behaviour, one output per case frame
  double scale[2] = {0, 0};         // the two restarts' s
};

// The windowed behaviour of the case (the schedule in the header comment), from fresh sessions.
Reference windowed_reference(const Model& m, const std::vector<ImageU8>& images) {
  const TinyCase& c = tiny_case();
  REQUIRE(c.n == 2);
  REQUIRE(c.N == 2);
  REQUIRE(images.size() == 12);
  Reference r;
  std::vector<FrameOutput> s0 = run_session(m, {0, 1, 2, 3, 4, 5}, images);
  std::vector<FrameOutput> s1 = run_session(m, {2, 4, 6, 7, 8, 9}, images);
  std::vector<FrameOutput> s2 = run_session(m, {6, 8, 10, 11}, images);
  std::vector<FrameOutput> seg1(s1.begin() + 2, s1.end()), seg2(s2.begin() + 2, s2.end());
  r.scale[0] = align_and_map({s0[2], s0[4]}, {s1[0], s1[1]}, &seg1);
  r.scale[1] = align_and_map({seg1[0], seg1[2]}, {s2[0], s2[1]}, &seg2);
  r.frames = std::move(s0);
  for (auto* seg : {&seg1, &seg2}) r.frames.insert(r.frames.end(), seg->begin(), seg->end());
  return r;
}

template <class Get>
double field_err(const std::vector<FrameOutput>& got, const std::vector<FrameOutput>& ref, Get get) {
  return rel_max_err(gather(got, get), gather(ref, get));
}

TEST_CASE(
    "windowed stream: restarts on lingbot-tiny-a match the official window alignment of fresh sessions") {
  if (!have_shared(kTinyCase)) return;
  const TinyCase& c = tiny_case();
  REQUIRE_MESSAGE(c.error.empty(), c.error);
  const Model* m = tiny_model(Precision::fp32);
  REQUIRE(m);
  const Reference ref = windowed_reference(*m, c.frames);
  std::vector<FrameOutput> out;
  for (int threads : {1, 2}) {
    CAPTURE(threads);
    std::unique_ptr<WindowedStream> s;
    REQUIRE(
        WindowedStream::create(*m, c.frames[0].height, c.frames[0].width, restart_options(threads), &s).ok());
    std::vector<FrameOutput> got;
    for (const ImageU8& f : c.frames) REQUIRE(s->push(f, &got).ok());
    REQUIRE(s->finish(&got).ok());
    REQUIRE(got.size() == c.frames.size());
    for (size_t i = 0; i < got.size(); ++i) CHECK(got[i].index == static_cast<int>(i));
    REQUIRE(s->restarts().size() == 2);
    CHECK(s->restarts()[0].at == 6);
    CHECK(s->restarts()[0].overlap == std::vector<int>{2, 4});
    CHECK(s->restarts()[1].at == 10);
    CHECK(s->restarts()[1].overlap == std::vector<int>{6, 8});
    for (const StreamRestart& r : s->restarts()) CHECK(r.kept_before == kMaxFrames);
    CHECK(s->restarts()[0].scale == doctest::Approx(ref.scale[0]).epsilon(1e-12));
    CHECK(s->restarts()[1].scale == doctest::Approx(ref.scale[1]).epsilon(1e-12));
    CHECK(ref.scale[0] != 1.0);
    CHECK(field_err(got, ref.frames, [](const FrameOutput& o) { return o.world_c2w; }) <= kSameTol);
    CHECK(field_err(
              got, ref.frames, [](const FrameOutput& o) -> const auto& { return o.depth; }) <= kSameTol);
    CHECK(field_err(got, ref.frames, [](const FrameOutput& o) { return o.pose_enc; }) == 0);
    CHECK(field_err(
              got, ref.frames, [](const FrameOutput& o) -> const auto& { return o.depth_conf; }) == 0);
    // Before the first restart the stream is the official one.
    const std::vector<FrameOutput> first(got.begin(), got.begin() + 6);
    const std::vector<float>& E = c.expected.at("c2w").data;
    CHECK(rel_max_err(gather(first, [](const FrameOutput& o) { return o.c2w; }),
                      std::vector<float>(E.begin(), E.begin() + 6 * 12)) <= kOutputTol);
    if (threads == 2) CHECK(field_err(got, out, [](const FrameOutput& o) { return o.world_c2w; }) == 0);
    out = std::move(got);
  }
}

// The re-anchoring session's phase 1 on the overlap is the full-attention window over those frames
// (test_window.cpp checks that window against the official one).
TEST_CASE("windowed stream: a restart's phase 1 on the overlap is the full-attention window over it") {
  if (!have_shared(kTinyCase)) return;
  const TinyCase& c = tiny_case();
  REQUIRE_MESSAGE(c.error.empty(), c.error);
  const Model* m = tiny_model(Precision::fp32);
  REQUIRE(m);
  const std::vector<FrameOutput> s1 = run_session(*m, {2, 4, 6}, c.frames);
  std::vector<FrameOutput> w;
  WindowOptions wo;
  wo.threads = 2;
  REQUIRE(run_window(*m, {&c.frames[2], &c.frames[4]}, wo, &w).ok());
  const std::vector<FrameOutput> overlap(s1.begin(), s1.begin() + 2);
  CHECK(field_err(overlap, w, [](const FrameOutput& o) { return o.c2w; }) <= kOutputTol);
  CHECK(field_err(
            overlap, w, [](const FrameOutput& o) -> const auto& { return o.depth; }) <= kOutputTol);
}

// The case's frames as a y4m mono stream (Y = the green channel, decoded as grey), and those grey frames.
std::vector<ImageU8> grey_frames(std::string* y4m) {
  const TinyCase& c = tiny_case();
  const int w = c.frames[0].width, h = c.frames[0].height;
  *y4m = "YUV4MPEG2 W" + std::to_string(w) + " H" + std::to_string(h) + " F10:1 Ip A1:1 Cmono\n";
  std::vector<ImageU8> grey;
  for (const ImageU8& f : c.frames) {
    ImageU8 g = f;
    *y4m += "FRAME\n";
    for (size_t p = 0; p < f.rgb.size(); p += 3) {
      const uint8_t v = f.rgb[p + 1];
      *y4m += static_cast<char>(v);
      g.rgb[p] = g.rgb[p + 1] = g.rgb[p + 2] = v;
    }
    grey.push_back(std::move(g));
  }
  return grey;
}

// `suremap infer` over the restarts: the dump is the windowed behaviour (c2w and depth aligned to the stream,
// pose_enc and depth_conf the sessions' own), from a folder and from a y4m stream on stdin; with
// --kv-keyframe-interval auto on stdin (the adaptive rule) every frame is dumped.
TEST_CASE("suremap infer: dumps over windowed restarts match the windowed behaviour (folder, y4m on stdin)") {
  if (!have_shared(kTinyCase)) return;
  const TinyCase& c = tiny_case();
  REQUIRE_MESSAGE(c.error.empty(), c.error);
  const auto exe = built_tool("suremap");
  if (exe.empty()) return;
  const Model* m = tiny_model(Precision::fp32);
  REQUIRE(m);
  const auto dir = tmp_dir("runtime-restart");
  std::string y4m;
  const std::vector<ImageU8> grey = grey_frames(&y4m);
  const auto clip = dir / "clip.y4m";
  std::ofstream(clip, std::ios::binary) << y4m;
  const std::string opts = " --width " + std::to_string(c.frames[0].width) + " --scale-frames " +
                           std::to_string(c.n) + " --kv-window " + std::to_string(c.k) + " --threads 2";
  const std::string fixed = opts + " --kv-keyframe-interval " + std::to_string(c.N) + " --kv-max-frames " +
                            std::to_string(kMaxFrames);
  struct Run {
    std::string frames, extra;
    const std::vector<ImageU8>* images;
  };
  for (const Run& r :
       {Run{(c.dir / "frames").string(), "", &c.frames}, Run{"-", " < " + clip.string(), &grey}}) {
    CAPTURE(r.frames);
    const auto dump = dir / "dump.safetensors";
    std::filesystem::remove(dump);
    const std::string cmd = exe.string() + " infer --model " + c.surew + " --frames " + r.frames + fixed +
                            " --dump " + dump.string() + r.extra + " > /dev/null";
    REQUIRE(std::system(cmd.c_str()) == 0);
    std::map<std::string, GoldenTensor> got;
    std::string err;
    REQUIRE_MESSAGE(read_safetensors(dump.string(), &got, &err), err);
    const Reference ref = windowed_reference(*m, *r.images);
    const auto pose = [](const FrameOutput& o) { return o.pose_enc; };
    const auto c2w = [](const FrameOutput& o) { return o.c2w; };
    const auto depth = [](const FrameOutput& o) -> const auto& {
      return o.depth;
    };
    const auto conf = [](const FrameOutput& o) -> const auto& {
      return o.depth_conf;
    };
    CHECK(got.at("c2w").shape == std::vector<int64_t>{12, 3, 4});
    CHECK(rel_max_err(got.at("c2w").data, gather(ref.frames, c2w)) <= kSameTol);
    CHECK(rel_max_err(got.at("depth").data, gather(ref.frames, depth)) <= kSameTol);
    CHECK(rel_max_err(got.at("pose_enc").data, gather(ref.frames, pose)) == 0);
    CHECK(rel_max_err(got.at("depth_conf").data, gather(ref.frames, conf)) == 0);
  }
  const auto dump = dir / "auto.safetensors";
  std::filesystem::remove(dump);
  const std::string cmd = exe.string() + " infer --model " + c.surew + " --frames -" + opts +
                          " --kv-keyframe-interval auto --kv-max-frames 3 --dump " + dump.string() + " < " +
                          clip.string() + " > " + (dir / "auto.stdout").string();
  REQUIRE(std::system(cmd.c_str()) == 0);
  std::map<std::string, GoldenTensor> got;
  std::string err;
  REQUIRE_MESSAGE(read_safetensors(dump.string(), &got, &err), err);
  CHECK(got.at("pose_enc").shape == std::vector<int64_t>{12, 9});
  std::ifstream so(dir / "auto.stdout");
  const std::string text((std::istreambuf_iterator<char>(so)), std::istreambuf_iterator<char>());
  CHECK(text.find("auto: adaptive") != std::string::npos);
}

}  // namespace
}  // namespace sure::test
